#include "storage/hdf5_result_reader.hpp"

#include <algorithm>
#include <stdexcept>

#include "storage/hdf5_handle.hpp"

namespace saltus::storage {

namespace {

constexpr const char* kGrains = "/particles/grains";

herr_t collect_link_name(hid_t /*group*/, const char* name, const H5L_info_t* /*info*/,
                         void* data) {
  static_cast<std::vector<std::string>*>(data)->emplace_back(name);
  return 0;
}

}  // namespace

struct Hdf5ResultReader::Handles {
  Hid file;
  bool swmr = false;

  Hid dataset(const std::string& path) const {
    Hid d(H5Dopen2(file.get(), path.c_str(), H5P_DEFAULT), "open " + path);
    // SWMR readers see a dataset's growth only after a refresh of its metadata.
    if (swmr) check_status(H5Drefresh(d.get()), "refresh " + path);
    return d;
  }

  static std::vector<hsize_t> dims(hid_t dataset, const std::string& path) {
    Hid space(H5Dget_space(dataset), "get dataspace " + path);
    const int rank = H5Sget_simple_extent_ndims(space.get());
    if (rank < 0) throw_hdf5_error("rank of " + path);
    std::vector<hsize_t> d(static_cast<std::size_t>(rank));
    if (rank > 0)
      check_status(H5Sget_simple_extent_dims(space.get(), d.data(), nullptr), "dims of " + path);
    return d;
  }

  hsize_t length(const std::string& path) const {
    Hid d = dataset(path);
    const auto ds = dims(d.get(), path);
    return ds.empty() ? 1 : ds[0];
  }

  // Rows [first, first + count) of a dataset, flattened row-major.
  template <class T>
  std::vector<T> rows(const std::string& path, hid_t memory_type, hsize_t first,
                      hsize_t count) const {
    Hid d = dataset(path);
    const auto ds = dims(d.get(), path);
    if (ds.empty()) {  // scalar dataset
      std::vector<T> out(1);
      check_status(H5Dread(d.get(), memory_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()),
                   "read " + path);
      return out;
    }
    if (first + count > ds[0]) throw std::out_of_range("rows beyond the end of " + path);
    std::vector<hsize_t> start(ds.size(), 0), extent = ds;
    start[0] = first;
    extent[0] = count;
    std::size_t elements = 1;
    for (hsize_t e : extent) elements *= static_cast<std::size_t>(e);
    std::vector<T> out(elements);
    if (elements == 0) return out;
    Hid file_space(H5Dget_space(d.get()), "get dataspace " + path);
    check_status(H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, start.data(), nullptr,
                                     extent.data(), nullptr),
                 "select rows of " + path);
    Hid memory_space(H5Screate_simple(static_cast<int>(extent.size()), extent.data(), nullptr),
                     "create memory dataspace");
    check_status(H5Dread(d.get(), memory_type, memory_space.get(), file_space.get(), H5P_DEFAULT,
                         out.data()),
                 "read " + path);
    return out;
  }

  template <class T>
  std::vector<T> all(const std::string& path, hid_t memory_type) const {
    return rows<T>(path, memory_type, 0, length(path));
  }

  bool exists(const std::string& path) const { return link_exists(file.get(), path); }

  // The first `count` doubles of a dataset that older files lack: zeros where it is absent.
  std::vector<double> doubles_or_zeros(const std::string& path, hsize_t count) const {
    if (!exists(path)) return std::vector<double>(static_cast<std::size_t>(count), 0.0);
    return rows<double>(path, H5T_NATIVE_DOUBLE, 0, count);
  }

  std::size_t frames() const {
    const std::string p = std::string(kGrains) + "/position";
    if (!exists(p + "/value")) return 0;
    return static_cast<std::size_t>(
        std::min({length(p + "/step"), length(p + "/time"), length(p + "/value")}));
  }
};

Hdf5ResultReader::Hdf5ResultReader(const std::filesystem::path& file)
    : handles_(std::make_unique<Handles>()) {
  Hdf5QuietErrors quiet;
  hid_t id = H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (id < 0) {
    H5Eclear2(H5E_DEFAULT);
    // Marked open for writing (live or killed SWMR writer): SWMR read needs no h5clear.
    Hid fapl(H5Pcreate(H5P_FILE_ACCESS), "create file access list");
    check_status(H5Pset_libver_bounds(fapl.get(), H5F_LIBVER_LATEST, H5F_LIBVER_LATEST),
                 "set libver bounds");
    id = H5Fopen(file.c_str(), H5F_ACC_RDONLY | H5F_ACC_SWMR_READ, fapl.get());
    if (id < 0) throw_hdf5_error("open " + file.string());
    swmr_ = true;
  }
  handles_->file = Hid(id, "open " + file.string());
  handles_->swmr = swmr_;
  if (!handles_->exists("/h5md") || !handles_->exists(std::string(kGrains) + "/box")) {
    throw Hdf5Error("HDF5: " + file.string() + " is not a Saltus result (no /h5md or grains box)");
  }
}

Hdf5ResultReader::~Hdf5ResultReader() = default;

bool Hdf5ResultReader::finalized() const {
  Hdf5QuietErrors quiet;
  if (!handles_->exists("/summary")) return false;
  Hid group(H5Gopen2(handles_->file.get(), "/summary", H5P_DEFAULT), "open /summary");
  return attribute_exists(group.get(), "json");
}

nlohmann::json Hdf5ResultReader::config() const {
  Hdf5QuietErrors quiet;
  Hid group(H5Gopen2(handles_->file.get(), "/parameters", H5P_DEFAULT), "open /parameters");
  return nlohmann::json::parse(read_string_attribute(group.get(), "config_json"));
}

std::string Hdf5ResultReader::saltus_version() const {
  Hdf5QuietErrors quiet;
  Hid group(H5Gopen2(handles_->file.get(), "/parameters", H5P_DEFAULT), "open /parameters");
  return read_string_attribute(group.get(), "saltus_version");
}

std::optional<nlohmann::json> Hdf5ResultReader::summary() const {
  if (!finalized()) return std::nullopt;
  Hdf5QuietErrors quiet;
  Hid group(H5Gopen2(handles_->file.get(), "/summary", H5P_DEFAULT), "open /summary");
  return nlohmann::json::parse(read_string_attribute(group.get(), "json"));
}

std::vector<std::string> Hdf5ResultReader::observable_names() const {
  Hdf5QuietErrors quiet;
  if (!handles_->exists("/observables")) return {};
  Hid group(H5Gopen2(handles_->file.get(), "/observables", H5P_DEFAULT), "open /observables");
  std::vector<std::string> names;
  check_status(
      H5Literate(group.get(), H5_INDEX_NAME, H5_ITER_INC, nullptr, collect_link_name, &names),
      "list /observables");
  std::erase_if(names, [&](const std::string& name) {
    return !handles_->exists("/observables/" + name + "/value");  // time-independent elements
  });
  std::sort(names.begin(), names.end());
  return names;
}

ObservableSeries Hdf5ResultReader::observable(const std::string& name) const {
  Hdf5QuietErrors quiet;
  const std::string g = "/observables/" + name;
  if (name.empty() || name.find('/') != std::string::npos || !handles_->exists(g + "/value")) {
    throw Hdf5Error("HDF5: no observable " + name);
  }
  const hsize_t n = std::min({handles_->length(g + "/step"), handles_->length(g + "/time"),
                              handles_->length(g + "/value")});
  ObservableSeries series;
  series.step = handles_->rows<std::int64_t>(g + "/step", H5T_NATIVE_INT64, 0, n);
  series.time = handles_->rows<double>(g + "/time", H5T_NATIVE_DOUBLE, 0, n);
  series.value = handles_->rows<double>(g + "/value", H5T_NATIVE_DOUBLE, 0, n);
  Hid value = handles_->dataset(g + "/value");
  const auto dims = Handles::dims(value.get(), g + "/value");
  series.columns = dims.size() > 1 ? static_cast<std::size_t>(dims[1]) : 1;
  return series;
}

std::vector<double> Hdf5ResultReader::wind_z() const {
  Hdf5QuietErrors quiet;
  if (!handles_->exists("/observables/wind_z")) return {};
  return handles_->all<double>("/observables/wind_z", H5T_NATIVE_DOUBLE);
}

std::size_t Hdf5ResultReader::particle_count() const {
  Hdf5QuietErrors quiet;
  return static_cast<std::size_t>(handles_->length(std::string(kGrains) + "/diameter"));
}

std::size_t Hdf5ResultReader::frame_count() const {
  Hdf5QuietErrors quiet;
  return handles_->frames();
}

solver::Vec3 Hdf5ResultReader::box_edges() const {
  Hdf5QuietErrors quiet;
  const auto e = handles_->all<double>(std::string(kGrains) + "/box/edges", H5T_NATIVE_DOUBLE);
  if (e.size() != 3) throw Hdf5Error("HDF5: box/edges is not a 3-vector");
  return {e[0], e[1], e[2]};
}

std::vector<double> Hdf5ResultReader::diameter() const {
  Hdf5QuietErrors quiet;
  return handles_->all<double>(std::string(kGrains) + "/diameter", H5T_NATIVE_DOUBLE);
}

std::vector<double> Hdf5ResultReader::mass() const {
  Hdf5QuietErrors quiet;
  return handles_->all<double>(std::string(kGrains) + "/mass", H5T_NATIVE_DOUBLE);
}

std::vector<std::int64_t> Hdf5ResultReader::frame_steps() const {
  Hdf5QuietErrors quiet;
  if (handles_->frames() == 0) return {};
  return handles_->rows<std::int64_t>(std::string(kGrains) + "/position/step", H5T_NATIVE_INT64, 0,
                                      handles_->frames());
}

std::vector<double> Hdf5ResultReader::frame_times() const {
  Hdf5QuietErrors quiet;
  if (handles_->frames() == 0) return {};
  return handles_->rows<double>(std::string(kGrains) + "/position/time", H5T_NATIVE_DOUBLE, 0,
                                handles_->frames());
}

std::vector<solver::Vec3> Hdf5ResultReader::frame_vectors(const std::string& element,
                                                          std::size_t frame) const {
  Hdf5QuietErrors quiet;
  if (frame >= handles_->frames()) {
    throw std::out_of_range("frame " + std::to_string(frame) + " of " +
                            std::to_string(handles_->frames()));
  }
  const auto flat = handles_->rows<double>(std::string(kGrains) + "/" + element + "/value",
                                           H5T_NATIVE_DOUBLE, frame, 1);
  std::vector<solver::Vec3> out(flat.size() / 3);
  for (std::size_t i = 0; i < out.size(); ++i)
    out[i] = {flat[3 * i], flat[3 * i + 1], flat[3 * i + 2]};
  return out;
}

std::vector<std::int32_t> Hdf5ResultReader::bonds_intact(std::size_t frame) const {
  Hdf5QuietErrors quiet;
  const std::string path = std::string(kGrains) + "/bonds_intact/value";
  if (!handles_->exists(path)) return {};
  if (frame >= handles_->frames()) {
    throw std::out_of_range("frame " + std::to_string(frame) + " of " +
                            std::to_string(handles_->frames()));
  }
  return handles_->rows<std::int32_t>(path, H5T_NATIVE_INT32, frame, 1);
}

std::vector<solver::SplashGrainRow> Hdf5ResultReader::splash_grains() const {
  Hdf5QuietErrors quiet;
  if (!handles_->exists("/splash/realization")) return {};
  const auto realization = handles_->all<std::int32_t>("/splash/realization", H5T_NATIVE_INT32);
  const hsize_t n = realization.size();
  const auto diameter = handles_->rows<double>("/splash/diameter", H5T_NATIVE_DOUBLE, 0, n);
  const auto speed = handles_->rows<double>("/splash/speed", H5T_NATIVE_DOUBLE, 0, n);
  const auto angle = handles_->rows<double>("/splash/angle_deg", H5T_NATIVE_DOUBLE, 0, n);
  const auto time = handles_->rows<double>("/splash/time", H5T_NATIVE_DOUBLE, 0, n);
  // Files written before lift-off heights were recorded have none (read as 0).
  const auto liftoff = handles_->doubles_or_zeros("/splash/liftoff_height", n);
  const auto streamwise = handles_->doubles_or_zeros("/splash/streamwise_velocity", n);
  std::vector<solver::SplashGrainRow> out(realization.size());
  for (std::size_t i = 0; i < out.size(); ++i) {
    out[i] = {realization[i], diameter[i], speed[i], angle[i], time[i], liftoff[i], streamwise[i]};
  }
  return out;
}

std::vector<solver::ReboundRow> Hdf5ResultReader::rebounds() const {
  Hdf5QuietErrors quiet;
  const std::string r = "/splash/rebound/";
  if (!handles_->exists(r + "realization")) return {};
  // realization is written last per append, so its length bounds the complete rows.
  const auto realization = handles_->all<std::int32_t>(r + "realization", H5T_NATIVE_INT32);
  const hsize_t n = realization.size();
  const auto rebounded = handles_->rows<std::uint8_t>(r + "rebounded", H5T_NATIVE_UINT8, 0, n);
  const auto speed = handles_->rows<double>(r + "speed", H5T_NATIVE_DOUBLE, 0, n);
  const auto angle = handles_->rows<double>(r + "angle_deg", H5T_NATIVE_DOUBLE, 0, n);
  const auto restitution =
      handles_->rows<double>(r + "vertical_restitution", H5T_NATIVE_DOUBLE, 0, n);
  const auto contact = handles_->doubles_or_zeros(r + "contact_height", n);
  const auto liftoff = handles_->doubles_or_zeros(r + "liftoff_height", n);
  const auto streamwise = handles_->doubles_or_zeros(r + "streamwise_velocity", n);
  std::vector<solver::ReboundRow> out(realization.size());
  for (std::size_t i = 0; i < out.size(); ++i) {
    out[i] = {realization[i], rebounded[i] != 0, speed[i], angle[i], restitution[i], contact[i],
              liftoff[i], streamwise[i]};
  }
  return out;
}

std::vector<solver::BondBreakRow> Hdf5ResultReader::bond_breaks() const {
  Hdf5QuietErrors quiet;
  const std::string b = "/observables/bond_breaks/";
  if (!handles_->exists(b + "realization")) return {};
  // realization is written last per append, so its length bounds the complete rows.
  const auto realization = handles_->all<std::int32_t>(b + "realization", H5T_NATIVE_INT32);
  const hsize_t n = realization.size();
  const auto grains = handles_->rows<std::int32_t>(b + "grains", H5T_NATIVE_INT32, 0, n);
  const auto position = handles_->rows<double>(b + "position", H5T_NATIVE_DOUBLE, 0, n);
  const auto time = handles_->rows<double>(b + "time", H5T_NATIVE_DOUBLE, 0, n);
  const auto mode = handles_->rows<std::uint8_t>(b + "mode", H5T_NATIVE_UINT8, 0, n);
  std::vector<solver::BondBreakRow> out(realization.size());
  for (std::size_t i = 0; i < out.size(); ++i) {
    out[i] = {realization[i],
              static_cast<std::uint32_t>(grains[2 * i]),
              static_cast<std::uint32_t>(grains[2 * i + 1]),
              {position[3 * i], position[3 * i + 1], position[3 * i + 2]},
              time[i],
              mode[i]};
  }
  return out;
}

}  // namespace saltus::storage
