/* ----------------------------------------------------------------------
   Checked parsing of command arguments (LIGGGHTS 3.8 has no utils::).

   Every failure is an error->all() that names the command, the argument,
   the offending text and what was expected, e.g.
     fix bgk/collision: rate K_S = 'abc': expected a real number > 0
------------------------------------------------------------------------- */

#ifndef BGK_CHECKED_ARGS_H
#define BGK_CHECKED_ARGS_H

#include "error.h"

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <sstream>
#include <string>

namespace BGK {

// Shortest text that reads back as the same double (as Python's repr).
inline std::string format_real(double x)
{
  char buf[32];
  const auto res = std::to_chars(buf, buf + sizeof buf, x);
  return std::string(buf, res.ptr);
}

// The file and line an error is raised from, the FLERR pair of LIGGGHTS.
// As a defaulted last argument it is the caller's (C++20's
// std::source_location in C++17), so that the "(file:line)" of an error names
// the line of the fix that raised it, not a line of this header. The file is
// relative to the repository: CMakeLists.txt maps the source root away
// (-fmacro-prefix-map), for __FILE__ (FLERR) and for this alike.
struct SourceLocation {
  const char *file;
  int line;
  static constexpr SourceLocation here(const char *file = __builtin_FILE(), int line = __builtin_LINE())
  {
    return {file, line};
  }
};

// error->all() / error->one() with a std::string message; neither returns.
[[noreturn]] inline void fail_all(LAMMPS_NS::Error *error, const std::string &msg,
                                  SourceLocation at = SourceLocation::here())
{
  error->all(at.file, at.line, msg.c_str());
  std::abort();  // not reached: error->all() exits
}

[[noreturn]] inline void fail_one(LAMMPS_NS::Error *error, const std::string &msg,
                                  SourceLocation at = SourceLocation::here())
{
  error->one(at.file, at.line, msg.c_str());
  std::abort();  // not reached: error->one() aborts
}

// Bounds of an accepted real interval; use -inf/+inf for "unbounded".
struct RealRange {
  double lo, hi;
  bool lo_open, hi_open;
  std::string describe() const
  {
    if (std::isinf(lo) && std::isinf(hi)) return "a finite real number";
    if (std::isinf(hi)) return std::string("a real number ") + (lo_open ? "> " : ">= ") + format_real(lo);
    if (std::isinf(lo)) return std::string("a real number ") + (hi_open ? "< " : "<= ") + format_real(hi);
    return std::string("a real number in ") + (lo_open ? "(" : "[") + format_real(lo) + ", " + format_real(hi) +
        (hi_open ? ")" : "]");
  }
  bool contains(double v) const
  {
    return (lo_open ? v > lo : v >= lo) && (hi_open ? v < hi : v <= hi);
  }
};

constexpr double kInf = std::numeric_limits<double>::infinity();
const RealRange kPositive{0.0, kInf, true, true};

class ArgParser {
 public:
  ArgParser(LAMMPS_NS::Error *error, std::string command) : error_(error), command_(std::move(command)) {}

  [[noreturn]] void fail(const std::string &what, SourceLocation at = SourceLocation::here()) const
  {
    fail_all(error_, command_ + ": " + what, at);
  }

  // Fails unless `count` values follow `keyword` at arg[iarg+1 ...].
  void need(int iarg, int narg, int count, const char *keyword, const char *usage,
            SourceLocation at = SourceLocation::here()) const
  {
    if (iarg + count >= narg) {
      std::ostringstream s;
      s << "keyword '" << keyword << "' needs " << count << " value" << (count == 1 ? "" : "s")
        << " (" << usage << "), got " << (narg - iarg - 1);
      fail(s.str(), at);
    }
  }

  double real(const char *what, const char *text, const RealRange &range,
              SourceLocation at = SourceLocation::here()) const
  {
    errno = 0;
    char *end = nullptr;
    const double v = std::strtod(text, &end);
    if (end == text || *end != '\0' || (errno == ERANGE && std::fabs(v) > 1.0) || !std::isfinite(v))
      fail(std::string(what) + " = '" + text + "': expected " + range.describe(), at);
    if (!range.contains(v)) fail(std::string(what) + " = '" + text + "': expected " + range.describe(), at);
    return v;
  }

  long integer(const char *what, const char *text, long min, long max = std::numeric_limits<long>::max(),
               SourceLocation at = SourceLocation::here()) const
  {
    errno = 0;
    char *end = nullptr;
    const long v = std::strtol(text, &end, 10);
    if (end == text || *end != '\0' || errno == ERANGE || v < min || v > max) {
      std::ostringstream s;
      s << what << " = '" << text << "': expected an integer >= " << min;
      if (max != std::numeric_limits<long>::max()) s << " and <= " << max;
      fail(s.str(), at);
    }
    return v;
  }


 private:
  LAMMPS_NS::Error *error_;
  std::string command_;
};

}  // namespace BGK

#endif
