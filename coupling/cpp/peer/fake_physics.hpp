// fake_physics.hpp - deterministic stand-ins for LIGGGHTS parcels and OpenFOAM fields,
// identical to bgk_coupling.testing (Python), so either side can check the other.
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

#include "bgkcoupling.hpp"

namespace bgkfake {

inline double frac(double a) { return a - std::floor(a); }

/// Local tags alive at exchange k: 1+2k .. 10+3k (low tags deleted, high tags inserted).
inline std::vector<std::int64_t> tags_at(int k, int channel) {
  std::vector<std::int64_t> t;
  for (std::int64_t i = 1 + 2 * k; i <= 10 + 3 * k; ++i) t.push_back(i + 1000000LL * channel);
  return t;
}

/// DEM->CFD message of exchange k on `channel`.
inline bgkcoupling::Message dem_parcels(const bgkcoupling::Schema& s, int k, int channel) {
  const auto tags = tags_at(k, channel);
  auto m = bgkcoupling::Message::parcels(bgkcoupling::MessageType::DemToCfd, s, tags.size());
  const auto x = m.f64("position");
  const auto v = m.f64("velocity");
  for (std::size_t i = 0; i < tags.size(); ++i) {
    const std::int64_t g = tags[i];
    const double t = static_cast<double>(g % 1000000);
    m.i64("tag")[i] = g;
    x[3 * i + 0] = frac(0.137 * t + 0.01 * k);
    x[3 * i + 1] = frac(0.271 * t);
    x[3 * i + 2] = frac(0.419 * t + 0.5);
    v[3 * i + 0] = 0.01 * t;
    v[3 * i + 1] = -0.02 * k;
    v[3 * i + 2] = 0.3;
    m.f64("radius")[i] = 1e-3 * static_cast<double>(1 + (g % 1000000) % 3);
    m.f64("n_p")[i] = static_cast<double>(1 + (g % 1000000) % 5);
    m.f64("density")[i] = 2500.0;
  }
  return m;
}

/// CFD->DEM answer to `req`, rows in reverse order (exercises matching by tag).
inline bgkcoupling::Message cfd_reply(const bgkcoupling::Schema& s, const bgkcoupling::Message& req) {
  const std::size_t n = req.parcel_count();
  auto m = bgkcoupling::Message::parcels(bgkcoupling::MessageType::CfdToDem, s, n);
  m.step = req.step;
  m.time = req.time;
  const auto x = req.f64("position");
  const auto v = req.f64("velocity");
  for (std::size_t j = 0; j < n; ++j) {
    const std::size_t i = n - 1 - j;  // source row
    const double ksl = req.f64("radius")[i] * req.f64("density")[i] + req.f64("n_p")[i];
    const double ug[3] = {x[3 * i + 1], -x[3 * i + 0], 0.5 * x[3 * i + 2]};
    m.i64("tag")[j] = req.i64("tag")[i];
    m.f64("ksl")[j] = ksl;
    for (int d = 0; d < 3; ++d) {
      m.f64("gas_velocity")[3 * j + d] = ug[d];
      m.f64("explicit_force")[3 * j + d] = ksl * (ug[d] - v[3 * i + d]);
    }
    m.i64("cell_id")[j] = static_cast<std::int64_t>(std::floor(x[3 * i] * 10) + 10 * std::floor(x[3 * i + 1] * 10) +
                                                    100 * std::floor(x[3 * i + 2] * 10));
    m.f64("cell_volume")[j] = 1e-3;
  }
  return m;
}

/// Number of values in `reply` (already reordered to `req`) that differ from cfd_reply(req).
inline std::size_t count_mismatches(const bgkcoupling::Schema& s, const bgkcoupling::Message& req,
                                    const bgkcoupling::Message& reply) {
  auto ref = cfd_reply(s, req);
  // cfd_reply reverses rows; reverse back to request order
  const std::size_t n = req.parcel_count();
  std::size_t bad = reply.parcel_count() == n ? 0 : 1;
  if (bad) return bad;
  for (const auto& c : ref.columns) {
    const std::size_t k = static_cast<std::size_t>(c.spec.components);
    const std::string& name = c.spec.name;
    const bool ints = c.spec.dtype == bgkcoupling::DType::I64;
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t d = 0; d < k; ++d) {
        const std::size_t a = i * k + d, b = (n - 1 - i) * k + d;
        if (ints) {
          bad += reply.i64(name)[a] != ref.i64(name)[b];
        } else {
          const double x = reply.f64(name)[a], y = ref.f64(name)[b];
          bad += std::fabs(x - y) > 1e-12 * std::max(1.0, std::fabs(y));
        }
      }
  }
  return bad;
}

}  // namespace bgkfake
