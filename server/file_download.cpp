#include "server/file_download.hpp"

#include <charconv>
#include <memory>
#include <vector>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include "server/problem.hpp"

namespace saltus::server {
namespace {

bool parse_u64(std::string_view text, std::uint64_t& out) {
  if (text.empty()) return false;
  for (char c : text)
    if (c < '0' || c > '9') return false;
  auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), out);
  return ec == std::errc() && ptr == text.data() + text.size();
}

std::string trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return std::string(s);
}

// An open file shared by the provider calls of one response.
struct OpenFile {
  int fd = -1;
  ~OpenFile() {
    if (fd >= 0) ::close(fd);
  }
};

}  // namespace

std::optional<ByteRange> parse_byte_range(const std::string& header, std::uint64_t size,
                                          bool& unsatisfiable) {
  unsatisfiable = false;
  const std::string value = trim(header);
  if (value.rfind("bytes=", 0) != 0) return std::nullopt;  // another unit: ignore Range
  const std::string spec = trim(std::string_view(value).substr(6));
  if (spec.find(',') != std::string::npos) return std::nullopt;  // several ranges: send all
  const auto dash = spec.find('-');
  if (dash == std::string::npos) return std::nullopt;
  const std::string first_text = trim(std::string_view(spec).substr(0, dash));
  const std::string last_text = trim(std::string_view(spec).substr(dash + 1));
  std::uint64_t first = 0, last = 0;
  if (first_text.empty()) {  // suffix: the last N bytes
    std::uint64_t n = 0;
    if (!parse_u64(last_text, n)) return std::nullopt;
    if (n == 0 || size == 0) {
      unsatisfiable = true;
      return std::nullopt;
    }
    n = std::min(n, size);
    return ByteRange{size - n, n};
  }
  if (!parse_u64(first_text, first)) return std::nullopt;
  if (last_text.empty())
    last = size == 0 ? 0 : size - 1;
  else if (!parse_u64(last_text, last) || last < first)
    return std::nullopt;  // invalid: ignore
  if (first >= size) {
    unsatisfiable = true;
    return std::nullopt;
  }
  last = std::min(last, size - 1);
  return ByteRange{first, last - first + 1};
}

std::string file_etag(const std::filesystem::path& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return {};
  const auto mtime_ns = static_cast<unsigned long long>(st.st_mtim.tv_sec) * 1000000000ULL +
                        static_cast<unsigned long long>(st.st_mtim.tv_nsec);
  char buf[96];
  std::snprintf(buf, sizeof buf, "\"%llx-%llx-%llx\"", static_cast<unsigned long long>(st.st_ino),
                static_cast<unsigned long long>(st.st_size), mtime_ns);
  return buf;
}

void send_file(const httplib::Request& req, httplib::Response& res,
               const std::filesystem::path& path, const std::string& content_type,
               const std::string& download_name) {
  auto file = std::make_shared<OpenFile>();
  file->fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  struct stat st {};
  if (file->fd < 0 || ::fstat(file->fd, &st) != 0) {
    send_problem(res, 404, "not-found", "Not Found", "the file is not available");
    return;
  }
  const auto size = static_cast<std::uint64_t>(st.st_size);
  const std::string etag = file_etag(path);
  res.set_header("Accept-Ranges", "bytes");
  res.set_header("ETag", etag);
  if (!download_name.empty())
    res.set_header("Content-Disposition", "attachment; filename=\"" + download_name + "\"");

  if (req.has_header("If-None-Match")) {
    const std::string inm = req.get_header_value("If-None-Match");
    if (inm == "*" || inm.find(etag) != std::string::npos) {
      res.status = 304;
      return;
    }
  }

  std::optional<ByteRange> range;
  if (req.has_header("Range")) {
    // If-Range with a validator that no longer matches: the client's partial copy is of
    // another file; send the whole new one (RFC 9110 §13.1.5).
    const bool if_range_ok =
        !req.has_header("If-Range") || req.get_header_value("If-Range") == etag;
    if (if_range_ok) {
      bool unsatisfiable = false;
      range = parse_byte_range(req.get_header_value("Range"), size, unsatisfiable);
      if (unsatisfiable) {
        res.set_header("Content-Range", "bytes */" + std::to_string(size));
        send_problem(res, 416, "range-not-satisfiable", "Range Not Satisfiable",
                     "the file has " + std::to_string(size) + " bytes");
        return;
      }
    }
  }

  const std::uint64_t first = range ? range->first : 0;
  const std::uint64_t length = range ? range->length : size;
  if (range) {
    res.status = 206;
    res.set_header("Content-Range", "bytes " + std::to_string(first) + "-" +
                                        std::to_string(first + length - 1) + "/" +
                                        std::to_string(size));
  } else {
    res.status = 200;
  }
  if (length == 0) {
    res.set_content("", content_type);
    return;
  }
  res.set_content_provider(static_cast<size_t>(length), content_type,
                           [file, first](size_t offset, size_t want, httplib::DataSink& sink) {
                             std::vector<char> buffer(std::min<size_t>(want, 256 * 1024));
                             const ssize_t got = ::pread(file->fd, buffer.data(), buffer.size(),
                                                         static_cast<off_t>(first + offset));
                             if (got <= 0)
                               return false;  // the file shrank under us: abort the response
                             return sink.write(buffer.data(), static_cast<size_t>(got));
                           });
}

}  // namespace saltus::server
