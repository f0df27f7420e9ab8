#include "storage/hdf5_bed_cache.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <stdexcept>
#include <system_error>
#include <vector>

#include <spdlog/spdlog.h>
#include <unistd.h>

#include "storage/hdf5_checkpoint_store.hpp"

namespace saltus::storage {

namespace fs = std::filesystem;

namespace {

constexpr auto kStaleTemporary = std::chrono::hours(1);

void check_key(const std::string& key) {
  const bool plain = std::all_of(key.begin(), key.end(), [](char c) {
    return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' ||
           c == '-';
  });
  if (key.empty() || key.size() > 128 || !plain)
    throw std::invalid_argument("bed cache key must be 1 to 128 of [A-Za-z0-9_-], got '" + key +
                                "'");
}

bool is_entry(const fs::path& p) {
  return p.extension() == ".h5";
}
bool is_temporary(const fs::path& p) {
  return p.filename().string().find(".h5.tmp.") != std::string::npos;
}

}  // namespace

Hdf5BedCache::Hdf5BedCache(fs::path folder, std::uintmax_t max_bytes)
    : folder_(std::move(folder)), max_bytes_(max_bytes) {}

fs::path Hdf5BedCache::entry_path(const std::string& key) const {
  check_key(key);
  return folder_ / (key + ".h5");
}

std::optional<solver::SolverState> Hdf5BedCache::load(const std::string& key) {
  const fs::path path = entry_path(key);
  std::error_code ec;
  if (!fs::exists(path, ec)) return std::nullopt;
  try {
    solver::SolverState state = read_solver_state_file(path);
    if (!state.header.is_object() || state.header.value("key", "") != key)
      throw std::runtime_error("its header names another key");
    fs::last_write_time(path, fs::file_time_type::clock::now(), ec);  // recently used
    return state;
  } catch (const std::exception& e) {
    spdlog::warn("bed cache: {} is unreadable ({}); treated as a miss", path.string(), e.what());
    return std::nullopt;
  }
}

void Hdf5BedCache::store(const std::string& key, const solver::SolverState& state) {
  const fs::path path = entry_path(key);
  fs::create_directories(folder_);
  // A temporary name of this writer alone: concurrent stores of one key never share a file.
  static std::atomic<std::uint64_t> counter{0};
  const fs::path tmp = folder_ / (key + ".h5.tmp." + std::to_string(::getpid()) + "." +
                                  std::to_string(counter.fetch_add(1)));
  write_solver_state_file(path, tmp, state);
  prune(path);
}

void Hdf5BedCache::prune(const fs::path& keep) const {
  struct Entry {
    fs::path path;
    fs::file_time_type used;
    std::uintmax_t bytes;
  };
  std::vector<Entry> entries;
  std::uintmax_t total = 0;
  const auto now = fs::file_time_type::clock::now();
  std::error_code ec;
  for (const auto& item : fs::directory_iterator(folder_, ec)) {
    std::error_code item_ec;
    const auto used = item.last_write_time(item_ec);
    if (item_ec || !item.is_regular_file(item_ec)) continue;  // removed meanwhile
    if (is_temporary(item.path())) {
      if (now - used > kStaleTemporary) fs::remove(item.path(), item_ec);
      continue;
    }
    if (!is_entry(item.path())) continue;
    const auto bytes = item.file_size(item_ec);
    if (item_ec) continue;
    entries.push_back({item.path(), used, bytes});
    total += bytes;
  }
  if (max_bytes_ == 0 || total <= max_bytes_) return;
  std::sort(entries.begin(), entries.end(),
            [](const Entry& a, const Entry& b) { return a.used < b.used; });
  for (const auto& e : entries) {
    if (total <= max_bytes_) break;
    if (e.path == keep) continue;
    std::error_code remove_ec;
    if (fs::remove(e.path, remove_ec)) {
      total -= e.bytes;
      spdlog::info("bed cache: removed {} (least recently used, cap {} bytes)", e.path.string(),
                   max_bytes_);
    }
  }
}

}  // namespace saltus::storage
