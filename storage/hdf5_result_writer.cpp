#include "storage/hdf5_result_writer.hpp"

#include <algorithm>
#include <map>
#include <stdexcept>
#include <type_traits>

#include "solver/core/version.hpp"
#include "storage/atomic_file.hpp"
#include "storage/hdf5_handle.hpp"
#include "storage/xdmf_sidecar.hpp"

namespace saltus::storage {

static_assert(sizeof(solver::Vec3) == 3 * sizeof(double) && std::is_standard_layout_v<solver::Vec3>,
              "Vec3 arrays are written to HDF5 as double[N][3]");

namespace {

constexpr const char* kGrains = "/particles/grains";
// Per-grain chunks are one frame of at most this many grains: 32768 x 3 x 8 B = 768 KiB,
// inside HDF5's default 1 MiB chunk cache per dataset (HDF5 user guide, "Chunking in HDF5").
constexpr hsize_t kMaxChunkGrains = 32768;
constexpr hsize_t kSeriesChunkRows = 1024;  // step, time, scalar observables: 8 KiB chunks

// The H5MD units module's `unit` attribute, as a variable-length UTF-8 string: h5py hands
// fixed-length strings to Python as bytes, and H5MD readers such as MDAnalysis then fail
// to look the unit up ("time unit 'b's'' is not recognized"; H5MD 1.1, docs/api.md).
void write_unit(hid_t dataset, const char* unit) {
  write_utf8_string_attribute(dataset, "unit", unit);
}

// What the bits of /particles/grains/flags mean (solver::ParticleFlag), stored beside them.
constexpr const char* kFlagsDescription =
    "bit field per grain, as at the start of the run: 1 fixed (bottom layer, never moves), "
    "2 impactor (the splash scene's projectile), 4 asleep (at rest, not integrated), "
    "8 flying (in a free-flight step)";

// SI units (H5MD units module) of the observables the solver is known to emit; counts and
// ratios are dimensionless and carry none, and so do names not listed here rather than a
// wrong unit.
const std::map<std::string, std::string>& observable_units() {
  static const std::map<std::string, std::string> units = {
      {"kinetic_energy", "J"},
      {"airborne_mass", "kg m-2"},
      // Streamwise momentum per bed area, summed over the run (solver/air/air_model.hpp).
      {"air_momentum_loss", "kg m-1 s-1"},
      {"grain_momentum_gain", "kg m-1 s-1"},
      {"velocity_z", "m s-1"},
      {"height", "m"},
      {"mass_flux", "kg m-1 s-1"},
      {"mass_flux_airborne", "kg m-1 s-1"},
      {"surface_shear_velocity", "m s-1"},
      {"bed_height", "m"},
      {"cloud_velocity", "m s-1"},
      {"airborne_velocity", "m s-1"},
      {"wind_profile", "m s-1"},
  };
  return units;
}

// One extendible dataset whose first dimension grows by appends.
struct Series {
  std::string path;
  hid_t memory_type = H5I_INVALID_HID;  // a predefined native type (never closed)
  std::vector<hsize_t> row_shape;       // the dimensions after the first
  hsize_t rows = 0;
  Hid id;

  std::size_t row_elements() const {
    std::size_t n = 1;
    for (hsize_t d : row_shape) n *= static_cast<std::size_t>(d);
    return n;
  }
};

Hid file_access_latest() {
  Hid fapl(H5Pcreate(H5P_FILE_ACCESS), "create file access list");
  // SWMR needs the 1.10 file format (HDF5 1.10 SWMR user guide).
  check_status(H5Pset_libver_bounds(fapl.get(), H5F_LIBVER_LATEST, H5F_LIBVER_LATEST),
               "set libver bounds");
  // H5Fclose fails while an object is still open instead of silently keeping the file open.
  check_status(H5Pset_fclose_degree(fapl.get(), H5F_CLOSE_SEMI), "set close degree");
  return fapl;
}

Hid create_group(hid_t file, const std::string& path) {
  Hid lcpl(H5Pcreate(H5P_LINK_CREATE), "create link creation list");
  check_status(H5Pset_create_intermediate_group(lcpl.get(), 1), "set intermediate groups");
  return Hid(H5Gcreate2(file, path.c_str(), lcpl.get(), H5P_DEFAULT, H5P_DEFAULT),
             "create group " + path);
}

void write_fixed_dataset(hid_t file, const std::string& path, hid_t file_type, hid_t memory_type,
                         const std::vector<hsize_t>& dims, const void* data, const char* unit) {
  Hid space(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr),
            "create dataspace " + path);
  Hid dataset(
      H5Dcreate2(file, path.c_str(), file_type, space.get(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
      "create dataset " + path);
  check_status(H5Dwrite(dataset.get(), memory_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data),
               "write " + path);
  if (unit != nullptr) write_unit(dataset.get(), unit);
}

void check_name(const std::string& name) {
  if (name.empty() || name.find('/') != std::string::npos || name == "." || name == "wind_z") {
    throw std::invalid_argument("observable name '" + name + "' is not a valid HDF5 element name");
  }
}

// Copies every top-level object of a (possibly crashed, SWMR-marked) result file into a
// fresh file: H5Ocopy keeps the hard links inside each copied group, the filters and the
// chunking; the copy carries no "open for writing" marks, so it opens read-write.
void copy_into_fresh_file(const std::filesystem::path& from, const std::filesystem::path& to) {
  hid_t old_id = H5Fopen(from.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (old_id < 0) {
    H5Eclear2(H5E_DEFAULT);
    Hid fapl = file_access_latest();
    old_id = H5Fopen(from.c_str(), H5F_ACC_RDONLY | H5F_ACC_SWMR_READ, fapl.get());
  }
  Hid old_file(old_id, "open " + from.string() + " to resume");
  Hid fapl = file_access_latest();
  Hid new_file(H5Fcreate(to.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl.get()),
               "create " + to.string());
  std::vector<std::string> names;
  check_status(H5Literate(
                   old_file.get(), H5_INDEX_NAME, H5_ITER_INC, nullptr,
                   [](hid_t, const char* name, const H5L_info_t*, void* data) -> herr_t {
                     static_cast<std::vector<std::string>*>(data)->emplace_back(name);
                     return 0;
                   },
                   &names),
               "list " + from.string());
  for (const auto& name : names) {
    check_status(H5Ocopy(old_file.get(), name.c_str(), new_file.get(), name.c_str(), H5P_DEFAULT,
                         H5P_DEFAULT),
                 "copy /" + name + " to resume");
  }
  const hid_t id = new_file.get();
  H5Iinc_ref(id);
  new_file.reset();
  check_status(H5Fclose(id), "close " + to.string());
}

}  // namespace

struct Hdf5ResultWriter::State {
  std::filesystem::path partial;
  int deflate_level = 4;
  Hid file;
  bool swmr = false;
  bool finished = false;
  std::size_t particles = 0;
  std::size_t wind_levels = 0;

  // Every extendible dataset, by path; the structure flags below say which exist.
  std::map<std::string, Series> series;
  bool frame_structure = false;
  bool bonds_structure = false;
  bool splash_structure = false;
  bool bond_break_structure = false;
  std::map<std::string, std::int64_t> last_step;  // per element, for monotonic steps
  std::vector<double> frame_times;

  Series& at(const std::string& path) { return series.at(path); }

  void create_series(const std::string& path, hid_t file_type, hid_t memory_type,
                     std::vector<hsize_t> row_shape, hsize_t chunk_rows, const void* fill,
                     const char* unit) {
    std::vector<hsize_t> dims{0}, max_dims{H5S_UNLIMITED}, chunk{chunk_rows};
    for (hsize_t d : row_shape) {
      dims.push_back(d);
      max_dims.push_back(d);
      chunk.push_back(std::max<hsize_t>(1, std::min(d, chunk.size() == 1 ? kMaxChunkGrains : d)));
    }
    Hid space(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), max_dims.data()),
              "create dataspace " + path);
    Hid dcpl(H5Pcreate(H5P_DATASET_CREATE), "create dataset creation list");
    check_status(H5Pset_chunk(dcpl.get(), static_cast<int>(chunk.size()), chunk.data()),
                 "set chunk " + path);
    check_status(H5Pset_shuffle(dcpl.get()), "set shuffle " + path);
    check_status(H5Pset_deflate(dcpl.get(), static_cast<unsigned>(deflate_level)),
                 "set deflate " + path);
    if (fill != nullptr)
      check_status(H5Pset_fill_value(dcpl.get(), memory_type, fill), "set fill " + path);
    Hid dataset(H5Dcreate2(file.get(), path.c_str(), file_type, space.get(), H5P_DEFAULT,
                           dcpl.get(), H5P_DEFAULT),
                "create dataset " + path);
    if (unit != nullptr) write_unit(dataset.get(), unit);
    Series s;
    s.path = path;
    s.memory_type = memory_type;
    s.row_shape = std::move(row_shape);
    s.id = std::move(dataset);
    series.emplace(path, std::move(s));
  }

  // step i8 [T] and time f8 [T] of an element.
  void create_step_time(const std::string& group) {
    create_series(group + "/step", H5T_STD_I64LE, H5T_NATIVE_INT64, {}, kSeriesChunkRows, nullptr,
                  nullptr);
    create_series(group + "/time", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {}, kSeriesChunkRows, nullptr,
                  "s");
  }

  void hard_link(const std::string& from, const std::string& to) {
    check_status(
        H5Lcreate_hard(file.get(), from.c_str(), file.get(), to.c_str(), H5P_DEFAULT, H5P_DEFAULT),
        "hard link " + to);
  }

  void append(Series& s, const void* data, hsize_t rows) {
    std::vector<hsize_t> dims{s.rows + rows}, start{s.rows}, count{rows};
    for (hsize_t d : s.row_shape) {
      dims.push_back(d);
      start.push_back(0);
      count.push_back(d);
    }
    check_status(H5Dset_extent(s.id.get(), dims.data()), "extend " + s.path);
    if (rows == 0) return;
    Hid file_space(H5Dget_space(s.id.get()), "get dataspace " + s.path);
    check_status(H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, start.data(), nullptr,
                                     count.data(), nullptr),
                 "select rows of " + s.path);
    Hid memory_space(H5Screate_simple(static_cast<int>(count.size()), count.data(), nullptr),
                     "create memory dataspace");
    check_status(H5Dwrite(s.id.get(), s.memory_type, memory_space.get(), file_space.get(),
                          H5P_DEFAULT, data),
                 "write " + s.path);
    s.rows += rows;
  }

  // Grows a dataset without writing: the new rows read as its fill value.
  void extend_to(Series& s, hsize_t rows) {
    std::vector<hsize_t> dims{rows};
    for (hsize_t d : s.row_shape) dims.push_back(d);
    check_status(H5Dset_extent(s.id.get(), dims.data()), "extend " + s.path);
    s.rows = rows;
  }

  void close_datasets() {
    for (auto& [path, s] : series) s.id.reset();
  }
  void open_datasets() {
    for (auto& [path, s] : series) {
      s.id = Hid(H5Dopen2(file.get(), path.c_str(), H5P_DEFAULT), "reopen " + path);
    }
  }

  void close_file() {
    close_datasets();
    if (file.valid()) {
      const hid_t id = file.get();
      // Release our reference through H5Fclose so that a failure to write the file is seen.
      H5Iinc_ref(id);
      file.reset();
      check_status(H5Fclose(id), "close " + partial.string());
    }
    swmr = false;
  }

  void open_file_read_write() {
    Hid fapl = file_access_latest();
    // A live SWMR reader (the daemon polling progress) holds a shared flock on the file,
    // and a locking reopen would fail with EAGAIN and kill the run. The file is this
    // writer's own; other openers are still kept out by the superblock's "open for
    // writing" mark, so the lock is skipped here (H5Pset_file_locking, HDF5 >= 1.10.7).
    check_status(H5Pset_file_locking(fapl.get(), false, true), "disable file locking");
    file = Hid(H5Fopen(partial.c_str(), H5F_ACC_RDWR, fapl.get()), "reopen " + partial.string());
    open_datasets();
  }

  void start_swmr() {
    check_status(H5Fflush(file.get(), H5F_SCOPE_LOCAL), "flush " + partial.string());
    // No open objects while switching: H5Fstart_swmr_write refreshes open datasets
    // itself, but nothing else may be open, so keep the moment simple.
    close_datasets();
    check_status(H5Fstart_swmr_write(file.get()), "start SWMR write on " + partial.string());
    open_datasets();
    swmr = true;
  }

  // Runs `create` with SWMR off (objects and attributes cannot be created under SWMR in
  // HDF5 1.10); if SWMR was on, the file is closed, reopened, changed, and SWMR restarted.
  template <class Create>
  void change_structure(Create&& create) {
    const bool was_swmr = swmr;
    if (was_swmr) {
      close_file();
      open_file_read_write();
    }
    create();
    if (was_swmr) start_swmr();
  }

  void create_frame_structure() {
    const std::string g = kGrains;
    create_group(file.get(), g + "/position");
    create_step_time(g + "/position");
    const std::vector<hsize_t> row{particles, 3};
    create_series(g + "/position/value", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, row, 1, nullptr, "m");
    for (const char* element : {"velocity", "angular_velocity"}) {
      create_group(file.get(), g + "/" + element);
      hard_link(g + "/position/step", g + "/" + element + "/step");
      hard_link(g + "/position/time", g + "/" + element + "/time");
    }
    create_series(g + "/velocity/value", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, row, 1, nullptr,
                  "m s-1");
    create_series(g + "/angular_velocity/value", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, row, 1, nullptr,
                  "s-1");
    frame_structure = true;
  }

  void create_bonds_structure() {
    const std::string g = std::string(kGrains) + "/bonds_intact";
    create_group(file.get(), g);
    hard_link(std::string(kGrains) + "/position/step", g + "/step");
    hard_link(std::string(kGrains) + "/position/time", g + "/time");
    const std::int32_t fill = -1;  // "no count recorded for this frame"
    create_series(g + "/value", H5T_STD_I32LE, H5T_NATIVE_INT32, {particles}, 1, &fill, nullptr);
    extend_to(at(g + "/value"), frame_times.size());
    bonds_structure = true;
  }

  // The /splash columns added after the first layout (name, unit), per table.
  static std::vector<std::pair<std::string, const char*>> added_splash_columns(
      const std::string& table) {
    std::vector<std::pair<std::string, const char*>> added = {{"liftoff_height", "m"},
                                                              {"streamwise_velocity", "m s-1"}};
    if (table == "/splash/rebound/") added.push_back({"contact_height", "m"});
    return added;
  }
  void create_double_column(const std::string& path, const char* unit) {
    create_series(path, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {}, kSeriesChunkRows, nullptr, unit);
  }

  void create_splash_structure() {
    create_group(file.get(), "/splash/rebound");
    create_series("/splash/realization", H5T_STD_I32LE, H5T_NATIVE_INT32, {}, kSeriesChunkRows,
                  nullptr, nullptr);
    create_series("/splash/diameter", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {}, kSeriesChunkRows,
                  nullptr, "m");
    create_series("/splash/speed", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {}, kSeriesChunkRows, nullptr,
                  "m s-1");
    create_series("/splash/angle_deg", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {}, kSeriesChunkRows,
                  nullptr, "deg");
    create_series("/splash/time", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {}, kSeriesChunkRows, nullptr,
                  "s");
    const std::string r = "/splash/rebound/";
    create_series(r + "realization", H5T_STD_I32LE, H5T_NATIVE_INT32, {}, kSeriesChunkRows, nullptr,
                  nullptr);
    create_series(r + "rebounded", H5T_STD_U8LE, H5T_NATIVE_UINT8, {}, kSeriesChunkRows, nullptr,
                  nullptr);
    create_series(r + "speed", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {}, kSeriesChunkRows, nullptr,
                  "m s-1");
    create_series(r + "angle_deg", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {}, kSeriesChunkRows, nullptr,
                  "deg");
    create_series(r + "vertical_restitution", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {},
                  kSeriesChunkRows, nullptr, nullptr);
    for (const std::string table : {"/splash/", "/splash/rebound/"})
      for (const auto& [column, unit] : added_splash_columns(table))
        create_double_column(table + column, unit);
    splash_structure = true;
  }

  // /observables/bond_breaks (docs/results.md, "Broken bonds"): one row per broken bond.
  // Not an H5MD element (no step/value): readers of /observables skip it.
  static constexpr const char* kBondBreaks = "/observables/bond_breaks/";
  void create_bond_break_structure() {
    const std::string b = kBondBreaks;
    create_group(file.get(), b.substr(0, b.size() - 1));
    create_series(b + "grains", H5T_STD_I32LE, H5T_NATIVE_INT32, {2}, kSeriesChunkRows, nullptr,
                  nullptr);
    create_series(b + "position", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {3}, kSeriesChunkRows,
                  nullptr, "m");
    create_series(b + "time", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {}, kSeriesChunkRows, nullptr, "s");
    create_series(b + "mode", H5T_STD_U8LE, H5T_NATIVE_UINT8, {}, kSeriesChunkRows, nullptr, nullptr);
    create_series(b + "realization", H5T_STD_I32LE, H5T_NATIVE_INT32, {}, kSeriesChunkRows,
                  nullptr, nullptr);
    Hid mode(H5Dopen2(file.get(), (b + "mode").c_str(), H5P_DEFAULT), "open bond_breaks/mode");
    write_utf8_string_attribute(mode.get(), "description", "1 tension, 2 shear");
    bond_break_structure = true;
  }

  // Resume: keeps the rows of the realizations the checkpoint had completed (rows are
  // appended realization by realization, realization last).
  void adopt_bond_breaks(int realizations) {
    const std::string b = kBondBreaks;
    const std::vector<std::pair<std::string, hid_t>> columns = {{"grains", H5T_NATIVE_INT32},
                                                                {"position", H5T_NATIVE_DOUBLE},
                                                                {"time", H5T_NATIVE_DOUBLE},
                                                                {"mode", H5T_NATIVE_UINT8}};
    adopt(b + "realization", H5T_NATIVE_INT32);
    const auto realization = read_all<std::int32_t>(b + "realization");
    hsize_t keep = 0;
    while (keep < realization.size() && realization[keep] < realizations) ++keep;
    for (const auto& [column, type] : columns) {
      adopt(b + column, type);
      keep = std::min(keep, at(b + column).rows);
    }
    for (const auto& [column, type] : columns) extend_to(at(b + column), keep);
    extend_to(at(b + "realization"), keep);
    bond_break_structure = true;
  }

  void create_observable(const std::string& name) {
    const std::string g = "/observables/" + name;
    create_group(file.get(), g);
    create_step_time(g);
    const auto unit = observable_units().find(name);
    const char* unit_text = unit == observable_units().end() ? nullptr : unit->second.c_str();
    if (name == "wind_profile") {
      create_series(g + "/value", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {wind_levels},
                    std::max<hsize_t>(1, 8192 / std::max<std::size_t>(1, wind_levels)), nullptr,
                    unit_text);
    } else {
      create_series(g + "/value", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {}, kSeriesChunkRows, nullptr,
                    unit_text);
    }
  }

  void check_step(const std::string& element, std::int64_t step) {
    auto it = last_step.find(element);
    if (it != last_step.end() && step <= it->second) {
      throw std::invalid_argument("step " + std::to_string(step) + " of '" + element +
                                  "' does not follow step " + std::to_string(it->second) +
                                  " (H5MD steps increase monotonically)");
    }
    last_step[element] = step;
  }

  // Writes value rows first, then time, then step: a reader sizing by `step` never sees
  // a step whose value is missing.
  void append_sample(const std::string& group, std::int64_t step, double time, const void* value) {
    append(at(group + "/value"), value, 1);
    append(at(group + "/time"), &time, 1);
    append(at(group + "/step"), &step, 1);
  }

  // --- resume ---------------------------------------------------------------------------

  // Registers an extendible dataset that an earlier attempt created.
  void adopt(const std::string& path, hid_t memory_type) {
    Hid dataset(H5Dopen2(file.get(), path.c_str(), H5P_DEFAULT), "open " + path);
    Hid space(H5Dget_space(dataset.get()), "get dataspace " + path);
    const int rank = H5Sget_simple_extent_ndims(space.get());
    if (rank < 1) throw Hdf5Error("HDF5: " + path + " is not an extendible series");
    std::vector<hsize_t> dims(static_cast<std::size_t>(rank));
    check_status(H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr), "dims of " + path);
    Series series_entry;
    series_entry.path = path;
    series_entry.memory_type = memory_type;
    series_entry.row_shape.assign(dims.begin() + 1, dims.end());
    series_entry.rows = dims[0];
    series_entry.id = std::move(dataset);
    series.insert_or_assign(path, std::move(series_entry));
  }

  template <class T>
  std::vector<T> read_all(const std::string& path) {
    Series& entry = at(path);
    std::vector<T> values(static_cast<std::size_t>(entry.rows) * entry.row_elements());
    if (!values.empty()) {
      check_status(
          H5Dread(entry.id.get(), entry.memory_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data()),
          "read " + path);
    }
    return values;
  }

  // Keeps the samples of an element up to and including `last_kept`; its step and time
  // are those of `step_group`, shared by every dataset in `values`.
  void truncate_element(const std::string& element, const std::string& step_group,
                        const std::vector<std::string>& values, std::int64_t last_kept) {
    const auto steps = read_all<std::int64_t>(step_group + "/step");
    hsize_t keep = 0;
    while (keep < steps.size() && steps[keep] <= last_kept) ++keep;
    keep = std::min(keep, at(step_group + "/time").rows);
    for (const auto& v : values) keep = std::min(keep, at(v).rows);
    for (const auto& v : values) extend_to(at(v), keep);
    extend_to(at(step_group + "/time"), keep);
    extend_to(at(step_group + "/step"), keep);
    if (keep > 0) last_step[element] = steps[keep - 1];
  }

  void adopt_and_truncate(const Hdf5ResultWriterOptions& options) {
    const std::int64_t last = *options.resume_after_step;
    const std::string g = kGrains;
    if (link_exists(file.get(), g + "/position/value")) {
      adopt(g + "/position/step", H5T_NATIVE_INT64);
      adopt(g + "/position/time", H5T_NATIVE_DOUBLE);
      std::vector<std::string> values;
      for (const char* element : {"position", "velocity", "angular_velocity"}) {
        adopt(g + "/" + element + "/value", H5T_NATIVE_DOUBLE);
        values.push_back(g + "/" + element + "/value");
      }
      if (link_exists(file.get(), g + "/bonds_intact/value")) {
        adopt(g + "/bonds_intact/value", H5T_NATIVE_INT32);
        values.push_back(g + "/bonds_intact/value");
        bonds_structure = true;
      }
      truncate_element(g, g + "/position", values, last);
      frame_times = read_all<double>(g + "/position/time");
      frame_structure = true;
    }
    Hid observables(H5Gopen2(file.get(), "/observables", H5P_DEFAULT), "open /observables");
    std::vector<std::string> names;
    check_status(H5Literate(
                     observables.get(), H5_INDEX_NAME, H5_ITER_INC, nullptr,
                     [](hid_t, const char* name, const H5L_info_t*, void* data) -> herr_t {
                       static_cast<std::vector<std::string>*>(data)->emplace_back(name);
                       return 0;
                     },
                     &names),
                 "list /observables");
    for (const auto& name : names) {
      const std::string o = "/observables/" + name;
      if (!link_exists(file.get(), o + "/value")) continue;  // wind_z, time-independent
      adopt(o + "/step", H5T_NATIVE_INT64);
      adopt(o + "/time", H5T_NATIVE_DOUBLE);
      adopt(o + "/value", H5T_NATIVE_DOUBLE);
      truncate_element(name, o, {o + "/value"}, last);
    }
    if (link_exists(file.get(), "/splash/realization")) {
      // Rows are appended realization by realization: keep the leading rows of the
      // realizations the checkpoint had completed.
      for (const std::string table : {"/splash/", "/splash/rebound/"}) {
        adopt(table + "realization", H5T_NATIVE_INT32);
        const auto realization = read_all<std::int32_t>(table + "realization");
        hsize_t keep = 0;
        while (keep < realization.size() && realization[keep] < options.resume_splash_realizations)
          ++keep;
        std::vector<std::pair<std::string, hid_t>> columns = {{"speed", H5T_NATIVE_DOUBLE},
                                                              {"angle_deg", H5T_NATIVE_DOUBLE}};
        if (table == "/splash/") {
          columns.push_back({"diameter", H5T_NATIVE_DOUBLE});
          columns.push_back({"time", H5T_NATIVE_DOUBLE});
        } else {
          columns.push_back({"rebounded", H5T_NATIVE_UINT8});
          columns.push_back({"vertical_restitution", H5T_NATIVE_DOUBLE});
        }
        for (const auto& [column, type] : columns) {
          adopt(table + column, type);
          keep = std::min(keep, at(table + column).rows);
        }
        // Files of earlier versions lack these: created there, zero-filled.
        for (const auto& [column, unit] : added_splash_columns(table)) {
          if (link_exists(file.get(), table + column)) {
            adopt(table + column, H5T_NATIVE_DOUBLE);
            keep = std::min(keep, at(table + column).rows);
          } else {
            create_double_column(table + column, unit);
            extend_to(at(table + column), keep);
          }
          columns.push_back({column, H5T_NATIVE_DOUBLE});
        }
        for (const auto& [column, type] : columns) extend_to(at(table + column), keep);
        extend_to(at(table + "realization"), keep);
      }
      splash_structure = true;
    }
    if (link_exists(file.get(), std::string(kBondBreaks) + "realization"))
      adopt_bond_breaks(options.resume_splash_realizations);
  }
};

Hdf5ResultWriter::Hdf5ResultWriter(std::filesystem::path folder, Hdf5ResultWriterOptions options)
    : folder_(std::move(folder)), options_(std::move(options)) {
  if (options_.deflate_level < 0 || options_.deflate_level > 9) {
    throw std::invalid_argument("deflate_level must be in 0..9");
  }
}

Hdf5ResultWriter::~Hdf5ResultWriter() {
  if (!state_) return;
  Hdf5QuietErrors quiet;
  try {
    state_->close_file();
  } catch (const std::exception&) {
    // Destructors must not throw; the .partial file is left as after a crash.
  }
}

std::size_t Hdf5ResultWriter::frames_written() const {
  return state_ ? state_->frame_times.size() : 0;
}

void Hdf5ResultWriter::begin(const solver::RunDescription& run) {
  if (state_) throw std::logic_error("Hdf5ResultWriter::begin called twice");
  const std::size_t n = run.diameter.size();
  if (n == 0) throw std::invalid_argument("RunDescription has no grains");
  if (run.mass.size() != n)
    throw std::invalid_argument("RunDescription mass and diameter differ in length");
  if (!run.flags.empty() && run.flags.size() != n) {
    throw std::invalid_argument("RunDescription flags and diameter differ in length");
  }
  Hdf5QuietErrors quiet;
  std::filesystem::create_directories(folder_);
  auto state = std::make_unique<State>();
  state->partial = partial_path();
  state->deflate_level = options_.deflate_level;
  state->particles = n;
  state->wind_levels = run.wind_z.size();
  if (options_.resume_after_step && std::filesystem::exists(state->partial)) {
    const std::filesystem::path recovering = state->partial.string() + ".recovering";
    copy_into_fresh_file(state->partial, recovering);
    rename_durably(recovering, state->partial);
    state->open_file_read_write();
    const hid_t file = state->file.get();
    if (!link_exists(file, std::string(kGrains) + "/diameter")) {
      throw Hdf5Error("HDF5: " + state->partial.string() + " is not a Saltus result");
    }
    {
      Hid diameter(H5Dopen2(file, (std::string(kGrains) + "/diameter").c_str(), H5P_DEFAULT),
                   "open diameter");
      Hid space(H5Dget_space(diameter.get()), "get dataspace of diameter");
      if (H5Sget_simple_extent_npoints(space.get()) != static_cast<hssize_t>(n)) {
        throw std::invalid_argument("cannot resume " + state->partial.string() +
                                    ": it holds a different grain count");
      }
    }
    {
      Hid parameters(H5Gopen2(file, "/parameters", H5P_DEFAULT), "open /parameters");
      write_utf8_string_attribute(parameters.get(), "config_json", run.config.dump());
      Hid summary(H5Gopen2(file, "/summary", H5P_DEFAULT), "open /summary");
      if (attribute_exists(summary.get(), "json"))
        check_status(H5Adelete(summary.get(), "json"), "drop summary");
    }
    state->adopt_and_truncate(options_);
    state_ = std::move(state);
    return;
  }
  {
    // A new inode, not a truncation: a reader may still hold the old .partial open.
    std::filesystem::remove(state->partial);
    Hid fapl = file_access_latest();
    state->file = Hid(H5Fcreate(state->partial.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl.get()),
                      "create " + state->partial.string());
  }
  const hid_t file = state->file.get();

  {  // H5MD 1.1 metadata (the H5MD 1.1 specification, nongnu.org/h5md)
    Hid h5md = create_group(file, "/h5md");
    write_int_array_attribute(h5md.get(), "version", {1, 1});
    Hid author = create_group(file, "/h5md/author");
    write_fixed_string_attribute(author.get(), "name", options_.author);
    Hid creator = create_group(file, "/h5md/creator");
    write_fixed_string_attribute(creator.get(), "name", "saltus");
    write_fixed_string_attribute(creator.get(), "version", solver::saltus_version());
    Hid units = create_group(file, "/h5md/modules/units");
    write_int_array_attribute(units.get(), "version", {1, 0});
    write_fixed_string_attribute(units.get(), "system", "SI");
  }
  {
    Hid parameters = create_group(file, "/parameters");
    write_utf8_string_attribute(parameters.get(), "config_json", run.config.dump());
    write_fixed_string_attribute(parameters.get(), "saltus_version", solver::saltus_version());
    write_double_attribute(parameters.get(), "time_step", run.time_step);
  }
  {
    const std::string g = kGrains;
    Hid box = create_group(file, g + "/box");
    write_int_attribute(box.get(), "dimension", 3);
    write_fixed_string_array_attribute(box.get(), "boundary", {"periodic", "periodic", "none"});
    const double edges[3] = {run.box.x, run.box.y, run.box.z};
    write_fixed_dataset(file, g + "/box/edges", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {3}, edges, "m");
    write_fixed_dataset(file, g + "/diameter", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {n},
                        run.diameter.data(), "m");
    write_fixed_dataset(file, g + "/mass", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {n}, run.mass.data(),
                        "kg");
    const std::vector<std::uint8_t> flags =
        run.flags.empty() ? std::vector<std::uint8_t>(n, 0) : run.flags;
    write_fixed_dataset(file, g + "/flags", H5T_STD_U8LE, H5T_NATIVE_UINT8, {n}, flags.data(),
                        nullptr);
    Hid flags_dataset(H5Dopen2(file, (g + "/flags").c_str(), H5P_DEFAULT), "open flags");
    write_utf8_string_attribute(flags_dataset.get(), "description", kFlagsDescription);
  }
  {
    Hid observables = create_group(file, "/observables");
    if (!run.wind_z.empty()) {
      write_fixed_dataset(file, "/observables/wind_z", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE,
                          {run.wind_z.size()}, run.wind_z.data(), "m");
    }
    Hid summary = create_group(file, "/summary");
  }
  const auto output = run.config.find("output");
  const bool snapshots =
      output == run.config.end() || !output->is_object() || output->value("snapshots", true);
  if (snapshots) state->create_frame_structure();
  if (run.config.value("scene", std::string()) == "splash") {
    state->create_splash_structure();
    state->create_bond_break_structure();
  }
  state_ = std::move(state);
}

void Hdf5ResultWriter::frame(std::int64_t step, double time, const solver::Particles& particles,
                             const std::vector<std::int32_t>& bonds_intact) {
  if (!state_ || state_->finished)
    throw std::logic_error("Hdf5ResultWriter::frame outside begin..finish");
  State& s = *state_;
  if (particles.size() != s.particles || particles.position.size() != s.particles ||
      particles.velocity.size() != s.particles ||
      particles.angular_velocity.size() != s.particles) {
    throw std::invalid_argument("frame has " + std::to_string(particles.size()) +
                                " grains, the run " + std::to_string(s.particles));
  }
  if (!bonds_intact.empty() && bonds_intact.size() != s.particles) {
    throw std::invalid_argument("bonds_intact has " + std::to_string(bonds_intact.size()) +
                                " entries, the run " + std::to_string(s.particles) + " grains");
  }
  Hdf5QuietErrors quiet;
  s.check_step("/particles/grains", step);  // no observable name holds a slash
  if (!s.frame_structure) s.change_structure([&] { s.create_frame_structure(); });
  if (!bonds_intact.empty() && !s.bonds_structure)
    s.change_structure([&] { s.create_bonds_structure(); });

  const std::string g = kGrains;
  s.append(s.at(g + "/position/value"), particles.position.data(), 1);
  s.append(s.at(g + "/velocity/value"), particles.velocity.data(), 1);
  s.append(s.at(g + "/angular_velocity/value"), particles.angular_velocity.data(), 1);
  if (s.bonds_structure) {
    Series& bonds = s.at(g + "/bonds_intact/value");
    if (bonds_intact.empty()) {
      s.extend_to(bonds, bonds.rows + 1);
    } else {
      s.append(bonds, bonds_intact.data(), 1);
    }
  }
  s.append(s.at(g + "/position/time"), &time, 1);
  s.append(s.at(g + "/position/step"), &step, 1);
  s.frame_times.push_back(time);
}

void Hdf5ResultWriter::observables(const solver::ObservableRow& row) {
  if (!state_ || state_->finished)
    throw std::logic_error("Hdf5ResultWriter::observables outside begin..finish");
  State& s = *state_;
  std::vector<std::string> missing;
  for (const auto& [name, value] : row.values) {
    check_name(name);
    if (name == "wind_profile")
      throw std::invalid_argument("wind_profile is a vector: use ObservableRow::wind_profile");
    if (!s.series.contains("/observables/" + name + "/value")) missing.push_back(name);
  }
  if (!row.wind_profile.empty()) {
    if (row.wind_profile.size() != s.wind_levels) {
      throw std::invalid_argument("wind_profile has " + std::to_string(row.wind_profile.size()) +
                                  " levels, RunDescription::wind_z " +
                                  std::to_string(s.wind_levels));
    }
    if (!s.series.contains("/observables/wind_profile/value")) missing.push_back("wind_profile");
  }
  Hdf5QuietErrors quiet;
  for (const auto& [name, value] : row.values) s.check_step(name, row.step);
  if (!row.wind_profile.empty()) s.check_step("wind_profile", row.step);
  if (!missing.empty()) {
    s.change_structure([&] {
      for (const auto& name : missing) s.create_observable(name);
    });
  }
  for (const auto& [name, value] : row.values)
    s.append_sample("/observables/" + name, row.step, row.time, &value);
  if (!row.wind_profile.empty()) {
    s.append_sample("/observables/wind_profile", row.step, row.time, row.wind_profile.data());
  }
}

void Hdf5ResultWriter::splash(const std::vector<solver::SplashGrainRow>& grains,
                              const std::vector<solver::ReboundRow>& rebounds) {
  if (!state_ || state_->finished)
    throw std::logic_error("Hdf5ResultWriter::splash outside begin..finish");
  State& s = *state_;
  Hdf5QuietErrors quiet;
  if (!s.splash_structure) s.change_structure([&] { s.create_splash_structure(); });
  const hsize_t g_rows = grains.size();
  std::vector<std::int32_t> realization;
  std::vector<double> diameter, speed, angle, time, liftoff, streamwise;
  for (const auto& g : grains) {
    realization.push_back(g.realization);
    diameter.push_back(g.diameter);
    speed.push_back(g.speed);
    angle.push_back(g.angle_deg);
    time.push_back(g.time);
    liftoff.push_back(g.liftoff_height);
    streamwise.push_back(g.streamwise_velocity);
  }
  // realization last, in both tables: readers size a table by it (see the reader).
  s.append(s.at("/splash/diameter"), diameter.data(), g_rows);
  s.append(s.at("/splash/speed"), speed.data(), g_rows);
  s.append(s.at("/splash/angle_deg"), angle.data(), g_rows);
  s.append(s.at("/splash/time"), time.data(), g_rows);
  s.append(s.at("/splash/liftoff_height"), liftoff.data(), g_rows);
  s.append(s.at("/splash/streamwise_velocity"), streamwise.data(), g_rows);
  s.append(s.at("/splash/realization"), realization.data(), g_rows);

  const hsize_t r_rows = rebounds.size();
  std::vector<std::int32_t> r_realization;
  std::vector<std::uint8_t> rebounded;
  std::vector<double> r_speed, r_angle, restitution, contact, r_liftoff, r_streamwise;
  for (const auto& r : rebounds) {
    r_realization.push_back(r.realization);
    rebounded.push_back(r.rebounded ? 1 : 0);
    r_speed.push_back(r.speed);
    r_angle.push_back(r.angle_deg);
    restitution.push_back(r.vertical_restitution);
    contact.push_back(r.contact_height);
    r_liftoff.push_back(r.liftoff_height);
    r_streamwise.push_back(r.streamwise_velocity);
  }
  s.append(s.at("/splash/rebound/rebounded"), rebounded.data(), r_rows);
  s.append(s.at("/splash/rebound/speed"), r_speed.data(), r_rows);
  s.append(s.at("/splash/rebound/angle_deg"), r_angle.data(), r_rows);
  s.append(s.at("/splash/rebound/vertical_restitution"), restitution.data(), r_rows);
  s.append(s.at("/splash/rebound/contact_height"), contact.data(), r_rows);
  s.append(s.at("/splash/rebound/liftoff_height"), r_liftoff.data(), r_rows);
  s.append(s.at("/splash/rebound/streamwise_velocity"), r_streamwise.data(), r_rows);
  s.append(s.at("/splash/rebound/realization"), r_realization.data(), r_rows);
}

void Hdf5ResultWriter::bond_breaks(const std::vector<solver::BondBreakRow>& breaks) {
  if (!state_ || state_->finished)
    throw std::logic_error("Hdf5ResultWriter::bond_breaks outside begin..finish");
  State& s = *state_;
  Hdf5QuietErrors quiet;
  if (!s.bond_break_structure) s.change_structure([&] { s.create_bond_break_structure(); });
  const hsize_t rows = breaks.size();
  std::vector<std::int32_t> grains, realization;
  std::vector<double> position, time;
  std::vector<std::uint8_t> mode;
  for (const auto& b : breaks) {
    grains.push_back(static_cast<std::int32_t>(b.first));
    grains.push_back(static_cast<std::int32_t>(b.second));
    position.insert(position.end(), {b.position.x, b.position.y, b.position.z});
    time.push_back(b.time);
    mode.push_back(b.mode);
    realization.push_back(b.realization);
  }
  const std::string t = State::kBondBreaks;
  s.append(s.at(t + "grains"), grains.data(), rows);
  s.append(s.at(t + "position"), position.data(), rows);
  s.append(s.at(t + "time"), time.data(), rows);
  s.append(s.at(t + "mode"), mode.data(), rows);
  s.append(s.at(t + "realization"), realization.data(), rows);  // last: readers size by it
}

void Hdf5ResultWriter::flush() {
  if (!state_ || state_->finished)
    throw std::logic_error("Hdf5ResultWriter::flush outside begin..finish");
  Hdf5QuietErrors quiet;
  State& s = *state_;
  if (!s.swmr) {
    s.start_swmr();  // flushes everything, then keeps the file readable from here on
  } else {
    check_status(H5Fflush(s.file.get(), H5F_SCOPE_LOCAL), "flush " + s.partial.string());
  }
}

void Hdf5ResultWriter::finish(const nlohmann::json& summary) {
  if (!state_ || state_->finished)
    throw std::logic_error("Hdf5ResultWriter::finish outside begin..finish");
  Hdf5QuietErrors quiet;
  State& s = *state_;
  // The summary attribute needs SWMR off: close, reopen, write, close.
  s.close_file();
  s.open_file_read_write();
  {
    Hid group(H5Gopen2(s.file.get(), "/summary", H5P_DEFAULT), "open /summary");
    write_utf8_string_attribute(group.get(), "json", summary.dump());
  }
  s.close_file();
  s.series.clear();
  s.finished = true;

  // Finalize protocol (LevelDB SetCurrentFile): fsync the closed file, rename, fsync the folder,
  // then the sidecars by temp file + fsync + rename.
  sync_path(s.partial);
  rename_durably(s.partial, result_path());
  XdmfGrainsLayout layout;
  layout.h5_file_name = result_path().filename().string();
  layout.particles = s.particles;
  layout.frame_times = s.frame_times;
  write_file_atomically(xdmf_path(), grains_xdmf(layout));
  if (options_.write_summary_json) write_file_atomically(summary_path(), summary.dump(2) + "\n");
}

}  // namespace saltus::storage
