// JobConfig: one job's configuration, the typed form of the job-config JSON document of
// the public contract (docs/api.md; machine form in api_spec/job_config.schema.json).
// Every key has a default that depends on the scene, so {"scene": "splash"} is a job.
//
// parse_job_config() is the one reader of a job-config document, for the command line and
// the daemon alike: it checks the JSON Schema first (types, ranges, allowed values and
// unknown keys, written in the schema only: config/job_config_schema.hpp), then fills the
// scene's defaults (config/scene_registry.hpp) and the user's values, then checks the
// semantic rules no schema can express (time step against the stability limit, box larger
// than a few grains). Every problem comes back at once with its JSON-pointer path.
// to_json() gives back the document with every default filled in.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "solver/air/wind_profile.hpp"
#include "solver/core/errors.hpp"

namespace saltus::solver {

enum class Scene { kCollision, kSettling, kBed, kSplash, kSaltation, kSplashCalibration };
const char* scene_name(Scene scene);

struct MaterialConfig {
  double density = 910.0;           // kg/m^3 (ice)
  double diameter_mean = 2.0e-4;    // m, lognormal mean
  double diameter_std = 5.0e-5;     // m, 0 = monodisperse
  double youngs_modulus = 1.0e7;    // Pa, effective (reduced) modulus, docs/model.md §2.2
  double stiffness_ratio = 2.5;     // k* = k_n / k_s
  double friction = 0.5;            // Coulomb mu
  double restitution = 0.9;         // binary normal restitution e_n
  double cohesion = 0.0;            // F_phi (N), bond tensile and shear strength
  // Parallel-bond radius ratio lambda: bonds of radius lambda min(R_1, R_2) that also carry
  // bending and twisting moments (docs/model.md §3.3, solver/dem/bond_law.hpp); 0 = the paper's
  // contact bond, which carries none.
  double bond_radius_ratio = 0.0;
};

enum class BedBottom { kFixedLayer, kWall };
// The top of the deposited bed (docs/model.md §10): the deposit's own, or levelled by a
// ruler at bed.height.
enum class BedTop { kDeposited, kLevelled };

struct BedConfig {
  double length = 4.0e-3;  // m, x (periodic)
  double width = 2.0e-3;   // m, y (periodic)
  double height = 2.4e-3;  // m, target bed depth
  double porosity = 0.6;   // target porosity
  BedBottom bottom = BedBottom::kFixedLayer;
  BedTop surface = BedTop::kDeposited;
};

struct ImpactorConfig {
  double speed = 3.1;      // m/s (70 sqrt(g<d>))
  double angle_deg = 30.0; // below horizontal
  double diameter = 2.0e-4;
  // Spin in the rolling direction, R ω / (V_i cos θ_i): 1 is the spin of a sphere rolling
  // on a floor at the impactor's horizontal speed, negative is backspin. Saltating grains
  // strike spinning (the DEM bed's impact_statistics report mean_impact_spin_ratio).
  double spin_ratio = 0.0;
};

// impactor.spin_ratio of a splash_calibration job by default (docs/model.md, "What the
// calibration's choices do").
inline constexpr double kCalibrationSpinRatio = 0.36;

enum class CollisionTarget { kParticle, kWall };

struct CollisionConfig {
  double speed = 1.0;       // m/s, relative normal approach speed
  double angle_deg = 90.0;  // 90 = head-on
  CollisionTarget target = CollisionTarget::kParticle;
};

enum class BedModel { kDem, kSplashFunction };

enum class ImpactPoints { kCommon, kIndependent };

// Scene splash_calibration: DEM splash impacts over this grid of impact speeds and angles,
// `realizations` impacts per point (splash_calibration_scene.hpp).
struct CalibrationConfig {
  // The grid reaches down to 0.15 m/s: saltation at its impact threshold keeps itself going
  // through slow impacts, and below the grid a draw takes the slowest point (docs/model.md,
  // "The default calibration against the DEM bed": with the 0.15 and 0.25 m/s points and 12 impacts
  // a point, u_tau,it came within 7.4 % of the DEM bed's over 3 seeds, against 17 % on
  // 0.5-3.1 m/s x 4).
  std::vector<double> speeds = {0.15, 0.25, 0.5, 1.0, 2.0, 3.1};  // V_i (m/s)
  std::vector<double> angles_deg = {12.0, 30.0, 60.0};  // θ_i below the horizontal (deg)
  // How high (in <d>, above h) an outgoing grain must rise to enter the table as a rebound
  // or an ejectum; the splash function launches exactly the grains that can rise that high.
  // 0.35 keeps the DEM bed's low hops (docs/model.md, "What the calibration's choices do"): over six tables the
  // splash-function bed's Q_s, L_s and u_tau,it differ from the DEM bed's by +5.5, +1 and
  // +4.9 % on average (±12 and ±25 % from table to table on Q_s and L_s); 1 (the paper's
  // splash criterion) put Q_s 35 % and L_s 83 % above.
  double liftoff_height = 0.35;
  // Independent settled beds the impacts of each point are spread over (realizations split
  // evenly, the first beds taking the remainder): one small bed's surface moves its splash
  // statistics by more than their sampling error (each bed about 17 % of its own,
  // docs/model.md "Pooled tables"). Bed 0 is the job's seed, bed b > 0 the seed + b * kCalibrationBedSeedStride.
  // With the default table, 192 impacts a point over 32 gently worn beds, the splash-function
  // bed's Q_s, L_s and u_tau,it sit +5.3, +7.3 and +4.8 % from the DEM bed's over seven
  // seeds, one table scattering by ±2.9, ±6.3 and ±0.5 % (5 of 7 within 10 % on all three);
  // 48 over 8 fresh beds came within 10 % on 1-3 of 4 (docs/model.md,
  // "The default calibration against the DEM bed").
  int beds = 32;
  // Whether every grid point strikes the same spots of its beds (kCommon: the n-th impact
  // on bed b is one spot for all points) or each point its own (kIndependent).
  ImpactPoints impact_points = ImpactPoints::kIndependent;
  // Wear (bed_wear.hpp): before its recorded impacts, each bed takes this many impacts of
  // wear_speed and wear_angle_deg, one after another, which are not recorded; the table's
  // impacts then strike the worn bed, as the saltation bed's grains strike a bed earlier
  // impacts have reworked. 0 = the freshly settled bed. Gentle wear (50 of 0.15 m/s at 30
  // deg) settles the sticky deposit's loosest grains without the dents of faster impacts:
  // 50 of 0.4 m/s at 21 deg (the DEM saltation bed's mean impact) put Q_s up to +26 % and
  // L_s up to +46 % (docs/model.md, "What the calibration's choices do").
  int wear_impacts = 50;
  double wear_speed = 0.15;      // m/s
  double wear_angle_deg = 30.0;  // deg below the horizontal
};
inline constexpr std::uint64_t kCalibrationBedSeedStride = 1000003;

struct SplashCalibration;  // solver/splash/splash_function.hpp

// Saltation with bed_model splash_function: the DEM calibration table the splash function
// resamples (the `calibration` of a splash_calibration job's summary); null = the Kok &
// Renno (2009) fallback.
struct SplashFunctionConfig {
  std::shared_ptr<const SplashCalibration> calibration;
  // Hard-sphere collisions between airborne grains (solver/dem/airborne_collisions.hpp), with
  // the material's restitution and friction, as the DEM bed's grains collide; false = they
  // fly through each other (docs/model.md, "The splash-function bed": the cost and effect).
  bool airborne_collisions = true;
  // How much the result owes to the table's finite sample: after the run, this many more
  // runs, each on a bootstrap replicate of the table (bootstrap_calibration) and its own
  // seed, whose spread of Q_s, L_s and u_tau,it the summary reports
  // (`calibration_uncertainty`); 0 = none. Needs a calibration.
  int uncertainty_tables = 0;
};
// Seed of uncertainty run b (1-based): the job's seed + b * this.
inline constexpr std::uint64_t kUncertaintySeedStride = 7919;

struct NumericsConfig {
  std::optional<double> time_step;  // s; empty = t_c,min / contact_steps
  int contact_steps = 25;
  double duration = 0.05;           // s of simulated time
  double output_interval = 1.0e-3;  // s between observable rows
  double wind_interval = 1.0e-4;    // s between wind-profile updates (Delta t_w)
  double checkpoint_interval = 0.0; // s of simulated time between checkpoints, 0 = none
  int threads = 0;                  // OpenMP threads, 0 = all available
  bool active_set = true;           // resting grains sleep (solver/dem/active_set.hpp)
  bool multirate = false;           // grains clear of all others take longer steps (free_flight.hpp)
  int multirate_max_ratio = 100;    // the longest such step in contact steps
};

struct OutputConfig {
  bool snapshots = true;
  double snapshot_interval = 1.0e-3;  // s
  // Saltation with the DEM bed: the summary's splash_table, a splash-function table of the
  // bed's own impacts over the run (splash_table_recorder.hpp).
  bool splash_table = false;
};

struct JobConfig {
  Scene scene = Scene::kSplash;
  std::string name;
  std::uint64_t seed = 1;
  double gravity = 9.81;
  MaterialConfig material;
  BedConfig bed;
  ImpactorConfig impactor;
  CollisionConfig collision;
  int realizations = 1;
  WindConfig wind;
  BedModel bed_model = BedModel::kDem;
  CalibrationConfig calibration;
  SplashFunctionConfig splash_function;
  NumericsConfig numerics;
  OutputConfig output;
};

// The defaults of a scene (the paper's setups; docs/api.md).
JobConfig default_job_config(Scene scene);

// The outcome of parse_job_config: the config, or every problem of the document.
struct JobConfigParse {
  std::optional<JobConfig> config;  // set exactly when `problems` is empty
  std::vector<FieldError> problems;
};

// Schema, then defaults and values, then the semantic rules (above).
JobConfigParse parse_job_config(const nlohmann::json& document);
// parse_job_config's config; throws ConfigError listing every problem.
JobConfig job_config_from_json(const nlohmann::json& document);
// The document with every default filled in (round-trips through job_config_from_json).
nlohmann::json to_json(const JobConfig& config);

// Semantic checks beyond types and ranges; throws ConfigError. Called by
// job_config_from_json; exposed for configs built in code.
void validate(const JobConfig& config);

}  // namespace saltus::solver
