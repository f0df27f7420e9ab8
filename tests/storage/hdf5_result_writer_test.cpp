// The result file of a short synthetic run, read back with the HDF5 C API
// (Hdf5ResultReader) and with h5py (check_result_layout.py, run by the system python that
// has python3-h5py), against the layout of docs/api.md "HDF5 result file".
#include "storage/hdf5_result_writer.hpp"

#include <cstdlib>
#include <fstream>
#include <sstream>

#include "tests/storage/synthetic_run.hpp"
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include "solver/core/version.hpp"
#include "storage/hdf5_handle.hpp"
#include "storage/hdf5_result_reader.hpp"
#include "storage/xdmf_sidecar.hpp"

namespace saltus::storage {
namespace {

using namespace saltus::storage::testing;

constexpr std::size_t kFrames = 10;

std::string read_all(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

nlohmann::json synthetic_summary() {
  return {{"scene", "splash"},
          {"saltus_version", solver::saltus_version()},
          {"steps", step_of(kFrames - 1)},
          {"splashed_count", {{"mean", 4.0}, {"stderr", 1.0}}},
          {"fragmentation_number", nullptr}};
}

std::vector<solver::SplashGrainRow> splash_rows(int realization, int count) {
  std::vector<solver::SplashGrainRow> rows;
  for (int k = 0; k < count; ++k) {
    rows.push_back({realization, 2.0e-4 + 1.0e-6 * k, 0.1 * (k + 1), 30.0 + k, 1.0e-3 * k,
                    -5.0e-5 + 1.0e-5 * k, 0.05 * (k - 2)});
  }
  return rows;
}

// Broken bonds of a realization: `count` rows, modes alternating tension and shear.
std::vector<solver::BondBreakRow> break_rows(int realization, int count) {
  std::vector<solver::BondBreakRow> rows;
  for (int k = 0; k < count; ++k) {
    rows.push_back({realization, static_cast<std::uint32_t>(k), static_cast<std::uint32_t>(k + 7),
                    {1.0e-4 * k, 2.0e-4, 3.0e-4 + realization * 1.0e-5}, 1.0e-4 * (k + 1),
                    static_cast<std::uint8_t>(1 + k % 2)});
  }
  return rows;
}

// The whole synthetic run: frames and observables flushed one by one, two splash
// realizations with their broken bonds, then finish().
void write_synthetic_run(const std::filesystem::path& folder) {
  Hdf5ResultWriter writer(folder);
  writer.begin(synthetic_run());
  for (std::size_t f = 0; f < kFrames; ++f) {
    write_frame(writer, f);
    if (f == 5) {
      writer.bond_breaks(break_rows(0, 4));
      writer.splash(splash_rows(0, 5), {{0, true, 1.5, 25.0, 0.6, 6.0e-5, 7.0e-5, 1.2}});
    }
  }
  writer.bond_breaks(break_rows(1, 2));
  writer.splash(splash_rows(1, 3), {{1, false, 0.0, 0.0, 0.0, 2.0e-5, 0.0, 0.0}});
  EXPECT_EQ(writer.frames_written(), kFrames);
  writer.finish(synthetic_summary());
}

nlohmann::json vectors_json(solver::Vec3 (*of)(std::size_t, std::size_t)) {
  nlohmann::json frames = nlohmann::json::array();
  for (std::size_t f = 0; f < kFrames; ++f) {
    nlohmann::json grains = nlohmann::json::array();
    for (std::size_t i = 0; i < kGrains; ++i) {
      const auto v = of(i, f);
      grains.push_back({v.x, v.y, v.z});
    }
    frames.push_back(grains);
  }
  return frames;
}

// What check_result_layout.py must find, value for value.
nlohmann::json expected_document() {
  const auto run = synthetic_run();
  nlohmann::json e;
  e["config"] = run.config;
  e["saltus_version"] = solver::saltus_version();
  e["particles"] = kGrains;
  e["frames"] = kFrames;
  e["box"] = {run.box.x, run.box.y, run.box.z};
  e["diameter"] = run.diameter;
  e["mass"] = run.mass;
  e["wind_z"] = run.wind_z;
  for (std::size_t f = 0; f < kFrames; ++f) {
    e["step"].push_back(step_of(f));
    e["time"].push_back(time_of(f));
    auto bonds = bonds_at(f);
    if (bonds.empty()) bonds.assign(kGrains, -1);
    e["bonds_intact"].push_back(bonds);
  }
  e["position"] = vectors_json(position_of);
  e["velocity"] = vectors_json(velocity_of);
  e["angular_velocity"] = vectors_json(angular_velocity_of);
  nlohmann::json observables;
  for (std::size_t f = 0; f < kFrames; ++f) {
    const auto row = observables_at(f);
    for (const auto& [name, value] : row.values) {
      observables[name]["step"].push_back(row.step);
      observables[name]["time"].push_back(row.time);
      observables[name]["value"].push_back(value);
    }
    observables["wind_profile"]["step"].push_back(row.step);
    observables["wind_profile"]["time"].push_back(row.time);
    observables["wind_profile"]["value"].push_back(row.wind_profile);
  }
  e["observables"] = observables;
  nlohmann::json splash;
  for (const auto& r : {splash_rows(0, 5), splash_rows(1, 3)}) {
    for (const auto& g : r) {
      splash["realization"].push_back(g.realization);
      splash["diameter"].push_back(g.diameter);
      splash["speed"].push_back(g.speed);
      splash["angle_deg"].push_back(g.angle_deg);
      splash["time"].push_back(g.time);
      splash["liftoff_height"].push_back(g.liftoff_height);
      splash["streamwise_velocity"].push_back(g.streamwise_velocity);
    }
  }
  splash["rebound"] = {{"realization", {0, 1}},
                       {"rebounded", {1, 0}},
                       {"speed", {1.5, 0.0}},
                       {"angle_deg", {25.0, 0.0}},
                       {"vertical_restitution", {0.6, 0.0}},
                       {"contact_height", {6.0e-5, 2.0e-5}},
                       {"liftoff_height", {7.0e-5, 0.0}},
                       {"streamwise_velocity", {1.2, 0.0}}};
  e["splash"] = splash;
  nlohmann::json breaks;
  for (const auto& r : {break_rows(0, 4), break_rows(1, 2)}) {
    for (const auto& b : r) {
      breaks["grains"].push_back({b.first, b.second});
      breaks["position"].push_back({b.position.x, b.position.y, b.position.z});
      breaks["time"].push_back(b.time);
      breaks["mode"].push_back(b.mode);
      breaks["realization"].push_back(b.realization);
    }
  }
  e["bond_breaks"] = breaks;
  e["summary"] = synthetic_summary();
  return e;
}

// Runs check_result_layout.py; returns its exit status and fills `output`.
int run_layout_check(const std::filesystem::path& folder, const std::filesystem::path& expected,
                     std::string& output) {
  const auto log = folder / "layout_check.log";
  const std::string command = std::string(SALTUS_PYTHON) + " " + SALTUS_SOURCE_DIR +
                              "/tests/storage/check_result_layout.py " +
                              (folder / "result.h5").string() + " " + expected.string() + " " +
                              (folder / "result.xmf").string() + " > " + log.string() + " 2>&1";
  const int status = std::system(command.c_str());
  output = read_all(log);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

TEST(Hdf5ResultWriter, FinalizesDurablyAndReadsBackWithTheCApi) {
  const auto folder = fresh_folder("finalized");
  write_synthetic_run(folder);
  EXPECT_FALSE(std::filesystem::exists(folder / "result.h5.partial"));
  ASSERT_TRUE(std::filesystem::exists(folder / "result.h5"));
  ASSERT_TRUE(std::filesystem::exists(folder / "result.xmf"));
  EXPECT_EQ(nlohmann::json::parse(read_all(folder / "summary.json")), synthetic_summary());

  Hdf5ResultReader reader(folder / "result.h5");
  EXPECT_FALSE(reader.swmr());
  EXPECT_TRUE(reader.finalized());
  EXPECT_EQ(reader.config(), synthetic_config());
  EXPECT_EQ(reader.saltus_version(), solver::saltus_version());
  ASSERT_TRUE(reader.summary().has_value());
  EXPECT_EQ(*reader.summary(), synthetic_summary());

  ASSERT_EQ(reader.particle_count(), kGrains);
  ASSERT_EQ(reader.frame_count(), kFrames);
  const auto box = reader.box_edges();
  EXPECT_EQ(box.x, 4.0e-3);
  EXPECT_EQ(box.z, 1.2e-2);
  EXPECT_EQ(reader.diameter()[7], diameter_of(7));
  EXPECT_EQ(reader.mass()[7], solver::sphere_mass(diameter_of(7), 910.0));
  const auto steps = reader.frame_steps();
  const auto times = reader.frame_times();
  for (std::size_t f = 0; f < kFrames; ++f) {
    EXPECT_EQ(steps[f], step_of(f));
    EXPECT_EQ(times[f], time_of(f));
  }
  const auto positions = reader.positions(7);
  ASSERT_EQ(positions.size(), kGrains);
  for (std::size_t i = 0; i < kGrains; ++i) {
    EXPECT_EQ(positions[i].x, position_of(i, 7).x);
    EXPECT_EQ(positions[i].y, position_of(i, 7).y);
    EXPECT_EQ(positions[i].z, position_of(i, 7).z);
  }
  EXPECT_EQ(reader.frame_vectors("velocity", 2)[11].x, velocity_of(11, 2).x);
  EXPECT_EQ(reader.frame_vectors("angular_velocity", 9)[5].z, angular_velocity_of(5, 9).z);
  EXPECT_THROW(reader.positions(kFrames), std::out_of_range);
  EXPECT_EQ(reader.bonds_intact(1),
            std::vector<std::int32_t>(kGrains, -1));  // before bonds appeared
  EXPECT_EQ(reader.bonds_intact(6), bonds_at(6));

  const std::vector<std::string> names = {
      "airborne_count", "bonds_broken_shear", "bonds_broken_tension",
      "kinetic_energy", "mass_flux",          "wind_profile"};
  EXPECT_EQ(reader.observable_names(), names);
  const auto energy = reader.observable("kinetic_energy");
  ASSERT_EQ(energy.size(), kFrames);
  EXPECT_EQ(energy.columns, 1u);
  EXPECT_EQ(energy.step[3], step_of(3));
  EXPECT_EQ(energy.time[3], time_of(3));
  EXPECT_EQ(energy.value[3], kinetic_energy_of(3));
  const auto flux = reader.observable("mass_flux");  // appeared at frame 4, under SWMR
  ASSERT_EQ(flux.size(), kFrames - 4);
  EXPECT_EQ(flux.step.front(), step_of(4));
  EXPECT_EQ(flux.value.back(), 1.0e-3 * (kFrames - 1));
  const auto wind = reader.observable("wind_profile");
  ASSERT_EQ(wind.size(), kFrames);
  ASSERT_EQ(wind.columns, kWindLevels);
  EXPECT_EQ(wind.value[8 * kWindLevels + 5], wind_of(5, 8));
  EXPECT_EQ(reader.wind_z(), synthetic_run().wind_z);
  EXPECT_THROW(reader.observable("no_such_thing"), Hdf5Error);

  const auto grains = reader.splash_grains();
  ASSERT_EQ(grains.size(), 8u);
  EXPECT_EQ(grains[6].realization, 1);
  EXPECT_EQ(grains[4].speed, 0.5);
  EXPECT_EQ(grains[4].liftoff_height, -5.0e-5 + 4.0e-5);
  EXPECT_EQ(grains[1].streamwise_velocity, -0.05);
  const auto rebounds = reader.rebounds();
  ASSERT_EQ(rebounds.size(), 2u);
  EXPECT_TRUE(rebounds[0].rebounded);
  EXPECT_FALSE(rebounds[1].rebounded);
  EXPECT_EQ(rebounds[0].vertical_restitution, 0.6);
  EXPECT_EQ(rebounds[0].contact_height, 6.0e-5);
  EXPECT_EQ(rebounds[0].liftoff_height, 7.0e-5);
  EXPECT_EQ(rebounds[0].streamwise_velocity, 1.2);
  EXPECT_EQ(rebounds[1].contact_height, 2.0e-5);
  std::filesystem::remove_all(folder);
}

TEST(Hdf5ResultWriter, MatchesTheContractLayoutInH5py) {
  const auto folder = fresh_folder("h5py");
  write_synthetic_run(folder);
  const auto expected = folder / "expected.json";
  std::ofstream(expected) << expected_document().dump();
  std::string output;
  EXPECT_EQ(run_layout_check(folder, expected, output), 0) << output;
  EXPECT_NE(output.find("layout OK"), std::string::npos) << output;
  std::filesystem::remove_all(folder);
}

TEST(Hdf5ResultWriter, LayoutCheckCatchesAWrongValue) {
  // The h5py check must be able to fail: one changed expectation makes it exit non-zero.
  const auto folder = fresh_folder("h5py_wrong");
  write_synthetic_run(folder);
  auto document = expected_document();
  document["position"][3][17][1] = 1.0;
  const auto expected = folder / "expected.json";
  std::ofstream(expected) << document.dump();
  std::string output;
  EXPECT_NE(run_layout_check(folder, expected, output), 0) << output;
  EXPECT_NE(output.find("position"), std::string::npos) << output;
  std::filesystem::remove_all(folder);
}

TEST(Hdf5ResultWriter, ResumesAKilledRunFromItsCheckpointStep) {
  // A child writes the synthetic run and is killed after frame 7; the checkpoint is taken
  // to be at frame 5 (after the first splash realization). The resumed writer must end with
  // exactly the file of an uninterrupted run: frames 6 and 7 of the killed attempt dropped
  // and written again, nothing twice.
  const auto folder = fresh_folder("resume");
  constexpr std::size_t kCheckpointFrame = 5;
  int pipe_fds[2];
  ASSERT_EQ(::pipe(pipe_fds), 0);
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    ::close(pipe_fds[0]);
    try {
      Hdf5ResultWriter writer(folder);
      writer.begin(synthetic_run());
      for (std::size_t f = 0; f < 400; ++f) {
        write_frame(writer, f);
        if (f == kCheckpointFrame) {
          writer.bond_breaks(break_rows(0, 4));
          writer.splash(splash_rows(0, 5), {{0, true, 1.5, 25.0, 0.6, 6.0e-5, 7.0e-5, 1.2}});
          writer.flush();
        }
        // After the checkpoint: realization 1's breaks, which the resume must drop.
        if (f == kCheckpointFrame + 1) writer.bond_breaks(break_rows(1, 2));
        const auto flushed = static_cast<std::uint32_t>(f + 1);
        if (::write(pipe_fds[1], &flushed, sizeof flushed) != sizeof flushed) ::_exit(4);
        ::usleep(2000);
      }
      ::_exit(0);
    } catch (...) {
      ::_exit(3);
    }
  }
  ::close(pipe_fds[1]);
  std::uint32_t flushed = 0;
  while (flushed < kCheckpointFrame + 3) {
    if (::read(pipe_fds[0], &flushed, sizeof flushed) != sizeof flushed) break;
  }
  ::kill(child, SIGKILL);
  int status = 0;
  ::waitpid(child, &status, 0);
  ::close(pipe_fds[0]);
  ASSERT_GE(flushed, kCheckpointFrame + 3) << "the writer child stopped early";

  {
    Hdf5ResultWriterOptions options;
    options.resume_after_step = step_of(kCheckpointFrame);
    options.resume_splash_realizations = 1;
    Hdf5ResultWriter writer(folder, options);
    writer.begin(synthetic_run());
    EXPECT_EQ(writer.frames_written(), kCheckpointFrame + 1);
    for (std::size_t f = kCheckpointFrame + 1; f < kFrames; ++f) write_frame(writer, f);
    writer.bond_breaks(break_rows(1, 2));
    writer.splash(splash_rows(1, 3), {{1, false, 0.0, 0.0, 0.0, 2.0e-5, 0.0, 0.0}});
    writer.finish(synthetic_summary());
  }
  EXPECT_FALSE(std::filesystem::exists(folder / "result.h5.partial"));
  EXPECT_FALSE(std::filesystem::exists(folder / "result.h5.partial.recovering"));
  const auto expected = folder / "expected.json";
  std::ofstream(expected) << expected_document().dump();
  std::string output;
  EXPECT_EQ(run_layout_check(folder, expected, output), 0) << output;
  std::filesystem::remove_all(folder);
}

TEST(Hdf5ResultWriter, ResumeWithoutAPartialStartsAFreshFile) {
  const auto folder = fresh_folder("resume_fresh");
  Hdf5ResultWriterOptions options;
  options.resume_after_step = 100;
  Hdf5ResultWriter writer(folder, options);
  writer.begin(synthetic_run());
  EXPECT_EQ(writer.frames_written(), 0u);
  write_frame(writer, 0);
  writer.finish({});
  EXPECT_EQ(Hdf5ResultReader(folder / "result.h5").frame_count(), 1u);
  std::filesystem::remove_all(folder);
}

TEST(Hdf5ResultWriter, WithoutSnapshotsKeepsGrainsAndWritesAnEmptySidecar) {
  const auto folder = fresh_folder("no_snapshots");
  {
    Hdf5ResultWriter writer(folder);
    writer.begin(synthetic_run(/*snapshots=*/false));
    writer.observables(observables_at(0));
    writer.flush();
    writer.observables(observables_at(1));
    writer.finish({{"scene", "splash"}});
  }
  Hdf5ResultReader reader(folder / "result.h5");
  EXPECT_EQ(reader.particle_count(), kGrains);
  EXPECT_EQ(reader.frame_count(), 0u);
  EXPECT_TRUE(reader.frame_times().empty());
  EXPECT_EQ(reader.observable("airborne_count").size(), 2u);
  const std::string xmf = read_all(folder / "result.xmf");
  EXPECT_NE(xmf.find("CollectionType=\"Temporal\""), std::string::npos);
  EXPECT_EQ(xmf.find("Polyvertex"), std::string::npos);
  std::filesystem::remove_all(folder);
}

TEST(Hdf5ResultWriter, RejectsInconsistentInput) {
  const auto folder = fresh_folder("reject");
  Hdf5ResultWriter writer(folder);
  EXPECT_THROW(writer.frame(0, 0.0, particles_at(0), {}), std::logic_error);
  writer.begin(synthetic_run());
  solver::Particles too_few = particles_at(0);
  too_few.radius.pop_back();
  EXPECT_THROW(writer.frame(0, 0.0, too_few, {}), std::invalid_argument);
  EXPECT_THROW(writer.frame(0, 0.0, particles_at(0), std::vector<std::int32_t>(3, 1)),
               std::invalid_argument);
  writer.frame(10, 0.0, particles_at(0), {});
  EXPECT_THROW(writer.frame(10, 0.0, particles_at(1), {}),
               std::invalid_argument);  // step must increase
  solver::ObservableRow bad = observables_at(0);
  bad.wind_profile.push_back(1.0);
  EXPECT_THROW(writer.observables(bad), std::invalid_argument);
  solver::ObservableRow slash;
  slash.values["a/b"] = 1.0;
  EXPECT_THROW(writer.observables(slash), std::invalid_argument);
  EXPECT_THROW(writer.begin(synthetic_run()), std::logic_error);
  writer.finish({});
  EXPECT_THROW(writer.flush(), std::logic_error);
  std::filesystem::remove_all(folder);
}

TEST(XdmfSidecar, EachFrameSelectsItsRowOfThePositionSeriesInXdmf3Syntax) {
  XdmfGrainsLayout layout;
  layout.particles = 4;
  layout.frame_times = {0.0, 0.5};
  const std::string xmf = grains_xdmf(layout);
  EXPECT_NE(xmf.find("<Time Value=\"0.5\"/>"), std::string::npos);
  // file:/path|start:stride:count:dataspace, the selection Xdmf3ReaderS reads.
  EXPECT_NE(xmf.find("<DataItem Dimensions=\"1 4 3\" NumberType=\"Float\" Precision=\"8\" "
                     "Format=\"HDF\">result.h5:/particles/grains/position/value|1 0 0:1 1 1:1 4 "
                     "3:2 4 3</DataItem>"),
            std::string::npos)
      << xmf;
  EXPECT_EQ(xmf.find("HyperSlab"), std::string::npos);
  for (const char* element : {"velocity", "angular_velocity"})
    EXPECT_NE(xmf.find(std::string("result.h5:/particles/grains/") + element + "/value|0 0 0:"),
              std::string::npos)
        << element;
  EXPECT_NE(
      xmf.find("<DataItem Dimensions=\"4\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">"
               "result.h5:/particles/grains/diameter"),
      std::string::npos);
  EXPECT_NE(xmf.find("result.h5:/particles/grains/mass</DataItem>"), std::string::npos);
  EXPECT_NE(xmf.find("NumberType=\"UChar\" Precision=\"1\" Format=\"HDF\">"
                     "result.h5:/particles/grains/flags</DataItem>"),
            std::string::npos);
}

TEST(XdmfSidecar, ADownloadedPairNamesItsOwnH5File) {
  XdmfGrainsLayout layout;
  layout.particles = 2;
  layout.frame_times = {0.0};
  const std::string renamed =
      rename_xdmf_h5_file(grains_xdmf(layout), "result.h5", "j_0123456789abcdef.h5");
  EXPECT_EQ(renamed.find("result.h5"), std::string::npos);
  EXPECT_NE(renamed.find(">j_0123456789abcdef.h5:/particles/grains/position/value|"),
            std::string::npos);
  EXPECT_NE(renamed.find(">j_0123456789abcdef.h5:/particles/grains/flags<"), std::string::npos);
}

}  // namespace
}  // namespace saltus::storage
