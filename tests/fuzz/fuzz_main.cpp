// aorl_fuzz: a seeded mutation driver for the fuzz targets (fuzz.hpp), independent of gtest and of libFuzzer.
//
//   aorl_fuzz --list
//   aorl_fuzz TARGET [--seconds S] [--runs N] [--seed K] [--max-bytes B] [--corpus DIR] [--findings DIR]
//   aorl_fuzz TARGET --replay FILE_OR_DIR...
//   aorl_fuzz TARGET --write-seeds DIR
//
// Mutation starts from the target's built-in seeds and the files of --corpus DIR; each input gets 1 to 8 mutations
// (bit flips, random and boundary bytes and words, insertions, deletions, duplicated ranges, truncation, splices with
// another seed, the target's tokens). Before an input runs it is written to FINDINGS/current-TARGET, so that a crash,
// a sanitizer report or a hang (a 10 s alarm) leaves it behind; an exception other than the expected aorl errors is
// saved as FINDINGS/exception-TARGET-N and ends the run with status 1. --replay runs the given inputs once each (the
// regression inputs under tests/data/fuzz/TARGET). --write-seeds writes the built-in seeds as DIR/seed-N. Prints
// executions and executions per second.

#include <csignal>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <string>
#include <vector>

#include "fuzz.hpp"

namespace {

namespace fs = std::filesystem;
using Bytes = std::vector<std::uint8_t>;

Bytes read_file(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void write_file(const fs::path& file, const Bytes& bytes) {
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
}

class Mutator {
 public:
  Mutator(std::uint64_t seed, const std::vector<Bytes>& pool, const std::vector<std::string>& tokens,
          std::size_t max_bytes)
      : rng_(seed), pool_(pool), tokens_(tokens), max_bytes_(max_bytes) {}

  Bytes next() {
    Bytes b = pool_[below(pool_.size())];
    const std::size_t n = 1 + below(8);
    for (std::size_t i = 0; i < n; ++i) mutate(b);
    if (b.size() > max_bytes_) b.resize(max_bytes_);
    return b;
  }

 private:
  std::size_t below(std::size_t n) { return n == 0 ? 0 : static_cast<std::size_t>(rng_() % n); }

  void mutate(Bytes& b) {
    static constexpr std::uint64_t kInteresting[] = {0,          1,          0x7f,       0x80,       0xff,
                                                     0x7fff,     0x8000,     0xffff,     0x7fffffff, 0x80000000,
                                                     0xffffffff, 1ull << 31, 1ull << 32, 1ull << 61, ~0ull};
    switch (below(b.empty() ? 3 : 10)) {
      case 0: {  // insert random bytes
        const std::size_t at = below(b.size() + 1), n = 1 + below(16);
        Bytes r(n);
        for (auto& x : r) x = static_cast<std::uint8_t>(rng_());
        b.insert(b.begin() + static_cast<std::ptrdiff_t>(at), r.begin(), r.end());
        break;
      }
      case 1: {  // insert a token
        if (tokens_.empty()) break;
        const std::string& t = tokens_[below(tokens_.size())];
        b.insert(b.begin() + static_cast<std::ptrdiff_t>(below(b.size() + 1)), t.begin(), t.end());
        break;
      }
      case 2: {  // splice: the head of this input and the tail of another
        const Bytes& other = pool_[below(pool_.size())];
        const std::size_t at = below(b.size() + 1), from = below(other.size() + 1);
        b.resize(at);
        b.insert(b.end(), other.begin() + static_cast<std::ptrdiff_t>(from), other.end());
        break;
      }
      case 3: b[below(b.size())] ^= static_cast<std::uint8_t>(1u << below(8)); break;
      case 4: b[below(b.size())] = static_cast<std::uint8_t>(rng_()); break;
      case 5: {  // a boundary value as 1, 2, 4 or 8 little-endian bytes
        const std::size_t width = std::size_t{1} << below(4);
        if (b.size() < width) break;
        const std::uint64_t v = kInteresting[below(std::size(kInteresting))];
        std::memcpy(b.data() + below(b.size() - width + 1), &v, width);
        break;
      }
      case 6: {  // delete a range
        const std::size_t at = below(b.size()), n = 1 + below(std::min<std::size_t>(b.size() - at, 64));
        b.erase(b.begin() + static_cast<std::ptrdiff_t>(at), b.begin() + static_cast<std::ptrdiff_t>(at + n));
        break;
      }
      case 7: {  // duplicate a range
        const std::size_t at = below(b.size()), n = 1 + below(std::min<std::size_t>(b.size() - at, 64));
        const Bytes r(b.begin() + static_cast<std::ptrdiff_t>(at), b.begin() + static_cast<std::ptrdiff_t>(at + n));
        b.insert(b.begin() + static_cast<std::ptrdiff_t>(below(b.size() + 1)), r.begin(), r.end());
        break;
      }
      case 8: b.resize(below(b.size() + 1)); break;  // truncate
      default: {  // an ASCII digit or sign, for text formats
        static constexpr char kChars[] = "0123456789-+.eE";
        b[below(b.size())] = static_cast<std::uint8_t>(kChars[below(sizeof kChars - 1)]);
        break;
      }
    }
  }

  std::mt19937_64 rng_;
  const std::vector<Bytes>& pool_;
  const std::vector<std::string>& tokens_;
  std::size_t max_bytes_;
};

int usage() {
  std::fprintf(stderr,
               "usage: aorl_fuzz --list\n"
               "       aorl_fuzz TARGET [--seconds S] [--runs N] [--seed K] [--max-bytes B] [--corpus DIR] "
               "[--findings DIR]\n"
               "       aorl_fuzz TARGET --replay FILE_OR_DIR...\n"
               "       aorl_fuzz TARGET --write-seeds DIR\n");
  return 2;
}

// Runs one input; returns false (after saving it) if it threw something other than the expected errors.
bool run_one(const aorl::fuzz::Target& target, const Bytes& input, const fs::path& findings, std::size_t index) {
  try {
    target.run(input.data(), input.size());
    return true;
  } catch (const std::exception& e) {
    const fs::path file = findings / ("exception-" + target.name + "-" + std::to_string(index));
    write_file(file, input);
    std::fprintf(stderr, "aorl_fuzz %s: unexpected exception on input %zu (%zu bytes, saved as %s): %s\n",
                 target.name.c_str(), index, input.size(), file.c_str(), e.what());
  }
  return false;
}

}  // namespace

int main(int argc, char** argv) {
  using aorl::fuzz::targets;
  if (argc < 2) return usage();
  const std::string first = argv[1];
  if (first == "--list") {
    for (const auto& t : targets()) std::printf("%s\n", t.name.c_str());
    return 0;
  }
  const aorl::fuzz::Target* target = nullptr;
  for (const auto& t : targets()) {
    if (t.name == first) target = &t;
  }
  if (!target) {
    std::fprintf(stderr, "aorl_fuzz: unknown target '%s' (--list lists them)\n", first.c_str());
    return 2;
  }

  if (argc == 4 && std::string(argv[2]) == "--write-seeds") {
    const fs::path dir = argv[3];
    fs::create_directories(dir);
    const std::vector<Bytes> seeds = target->seeds();
    for (std::size_t k = 0; k < seeds.size(); ++k) write_file(dir / ("seed-" + std::to_string(k)), seeds[k]);
    fs::remove_all(aorl::fuzz::scratch_dir());
    return 0;
  }

  double seconds = 10.0;
  std::size_t runs = 0, max_bytes = 65536;
  std::uint64_t seed = 1;
  std::vector<fs::path> corpus, replay;
  fs::path findings = fs::current_path();
  bool replaying = false;
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    const bool has_value = i + 1 < argc;
    if (a == "--replay") {
      replaying = true;
    } else if (replaying && a.rfind("--", 0) != 0) {
      replay.emplace_back(a);
    } else if (a == "--seconds" && has_value) {
      seconds = std::stod(argv[++i]);
    } else if (a == "--runs" && has_value) {
      runs = std::stoul(argv[++i]);
    } else if (a == "--seed" && has_value) {
      seed = std::stoull(argv[++i]);
    } else if (a == "--max-bytes" && has_value) {
      max_bytes = std::stoul(argv[++i]);
    } else if (a == "--corpus" && has_value) {
      corpus.emplace_back(argv[++i]);
    } else if (a == "--findings" && has_value) {
      findings = argv[++i];
    } else {
      return usage();
    }
  }
  fs::create_directories(findings);
  const fs::path current = findings / ("current-" + target->name);

  // Regression mode: every file once.
  if (replaying) {
    std::vector<fs::path> files;
    for (const fs::path& p : replay) {
      if (fs::is_directory(p)) {
        for (const auto& e : fs::directory_iterator(p)) {
          if (e.is_regular_file()) files.push_back(e.path());
        }
      } else {
        files.push_back(p);
      }
    }
    std::sort(files.begin(), files.end());
    std::size_t failed = 0;
    for (std::size_t k = 0; k < files.size(); ++k) {
      std::fprintf(stderr, "aorl_fuzz %s: %s\n", target->name.c_str(), files[k].c_str());
      ::alarm(10);
      if (!run_one(*target, read_file(files[k]), findings, k)) ++failed;
      ::alarm(0);
    }
    std::printf("aorl_fuzz %s: %zu regression inputs, %zu failed\n", target->name.c_str(), files.size(), failed);
    fs::remove_all(aorl::fuzz::scratch_dir());
    return failed == 0 ? 0 : 1;
  }

  // Mutation mode.
  std::vector<Bytes> pool = target->seeds();
  for (const fs::path& dir : corpus) {
    if (!fs::is_directory(dir)) continue;
    for (const auto& e : fs::directory_iterator(dir)) {
      if (e.is_regular_file()) pool.push_back(read_file(e.path()));
    }
  }
  if (pool.empty()) pool.emplace_back();
  Mutator mutator(seed, pool, target->tokens, max_bytes);
  const auto start = std::chrono::steady_clock::now();
  auto elapsed = [&start] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(); };
  std::size_t executions = 0;
  bool ok = true;
  // The seeds themselves first, then mutations until the time or the run count is spent.
  for (std::size_t k = 0; ok; ++k) {
    if (runs > 0 ? executions >= runs : elapsed() >= seconds) break;
    const Bytes input = k < pool.size() ? pool[k] : mutator.next();
    write_file(current, input);
    ::alarm(10);
    ok = run_one(*target, input, findings, k);
    ::alarm(0);
    ++executions;
  }
  fs::remove(current);
  fs::remove_all(aorl::fuzz::scratch_dir());
  const double s = elapsed();
  std::printf("aorl_fuzz %s: %zu executions in %.1f s (%.0f/s), seed %llu, %s\n", target->name.c_str(), executions, s,
              static_cast<double>(executions) / std::max(s, 1e-9), static_cast<unsigned long long>(seed),
              ok ? "no finding" : "FINDING");
  return ok ? 0 : 1;
}
