#include "server/auth.hpp"

#include <fstream>
#include <functional>
#include <stdexcept>

namespace saltus::server {

bool constant_time_equal(const std::string& a, const std::string& b) {
  // Walk the longer string in full so the loop does not stop at the first difference.
  const size_t n = std::max(a.size(), b.size());
  unsigned char diff = a.size() == b.size() ? 0 : 1;
  for (size_t i = 0; i < n; ++i) {
    const unsigned char x = i < a.size() ? static_cast<unsigned char>(a[i]) : 0;
    const unsigned char y = i < b.size() ? static_cast<unsigned char>(b[i]) : 0;
    diff |= static_cast<unsigned char>(x ^ y);
  }
  return diff == 0;
}

TokenList TokenList::from_file(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read token file " + path.string());
  std::vector<std::string> tokens;
  std::string line;
  while (std::getline(in, line)) {
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ' || line.back() == '\t'))
      line.pop_back();
    size_t start = line.find_first_not_of(" \t");
    if (start == std::string::npos || line[start] == '#') continue;
    tokens.push_back(line.substr(start));
  }
  if (tokens.empty()) throw std::runtime_error("token file " + path.string() + " holds no token");
  return TokenList(std::move(tokens));
}

std::optional<std::string> TokenList::authenticate(const std::string& authorization) const {
  constexpr std::string_view kScheme = "Bearer ";
  if (authorization.size() <= kScheme.size() ||
      authorization.compare(0, kScheme.size(), kScheme) != 0)
    return std::nullopt;
  const std::string presented = authorization.substr(kScheme.size());
  std::optional<size_t> match;
  for (size_t i = 0; i < tokens_.size(); ++i)  // no early exit: every token is compared
    if (constant_time_equal(presented, tokens_[i]) && !match) match = i;
  if (!match) return std::nullopt;
  return "token-" + std::to_string(*match + 1);
}

}  // namespace saltus::server
