// Settled-bed throughput benchmark (the peers' workload B1, shared/peers/README.md §2):
// 10^4 monodisperse 200 um grains on a flat frictional wall, k_n = 5000 N/m, k_t = 4000,
// e = 0.5 (the peers' dashpot, zeta = 0.215454), c_t = c_n / 2, mu = 0.5, dt = 3.88e-8 s,
// skin 2e-5 m, 2x10^4 steps from the same initial bed file (id x y z r).
//
//   dem_bed_bench BED_FILE [steps] [threads] [lanes] [screen] [order]
// lanes: the pair path (DemSettings::pair_lanes): 0 = the widest the CPU has (default),
// 1 = scalar, 4 = AVX2, 8 = AVX-512. screen: DemSettings::pair_screen, 1 (default) or 0.
// order: `slab` (default) puts the grains in slab_order (grain_order.hpp) as they are
// loaded; `file` keeps the file's order (layers from the bottom).
// prints one JSON line: particle_steps_per_second over the stepping loop only, loop and
// setup seconds, peak RSS, final translational and rotational kinetic energy, h_surf.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <sys/resource.h>

#include "solver/dem_system.hpp"
#include "solver/grain_order.hpp"
#include "solver/pair_kernel.hpp"

using namespace saltus::solver;

int main(int argc, char** argv) {
  if (argc < 2) {
    std::cerr << "usage: dem_bed_bench BED_FILE [steps] [threads] [lanes] [screen] [order]\n";
    return 2;
  }
  const long steps = argc > 2 ? std::stol(argv[2]) : 20000;
  const int threads = argc > 3 ? std::stoi(argv[3]) : 1;
  const int lanes = argc > 4 ? std::stoi(argv[4]) : 0;
  const bool screen = argc > 5 ? std::stoi(argv[5]) != 0 : true;
  const std::string order = argc > 6 ? argv[6] : "slab";
  if (order != "slab" && order != "file") {
    std::cerr << "order must be slab or file\n";
    return 2;
  }
  const double d = 2e-4, density = 910.0, lx = 0.008, ly = 0.004;

  const auto setup_start = std::chrono::steady_clock::now();
  std::ifstream in(argv[1]);
  if (!in) {
    std::cerr << "cannot read " << argv[1] << "\n";
    return 2;
  }
  Particles p;
  p.reserve(10000);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream s(line);
    long id;
    double x, y, z, r;
    s >> id >> x >> y >> z >> r;
    p.add({x, y, z}, r, density);
  }
  DemSettings settings;
  settings.box = {lx, ly, true};
  if (order == "slab") p = reordered(p, slab_order(p.position, settings.box, d));
  settings.stiffness.fixed_normal_stiffness = 5000.0;
  settings.stiffness.stiffness_ratio = 1.25;
  settings.damping_ratio = 0.2154537619662468;  // the peers' zeta for e = 0.5 (unclamped form)
  settings.tangential_damping_ratio = 0.5;      // c_t = c_n / 2
  settings.friction = 0.5;
  settings.gravity = 9.81;
  settings.time_step = 3.88e-8;
  settings.skin = 2e-5;
  settings.threads = threads;
  settings.pair_lanes = lanes;
  settings.pair_screen = screen;
  DemSystem system(std::move(p), settings);
  system.refresh_forces();
  const double setup =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - setup_start).count();

  const auto start = std::chrono::steady_clock::now();
  system.run(steps);
  const double loop =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

  const auto& q = system.particles();
  double ke_trans = 0.0, ke_rot = 0.0;
  for (std::size_t i = 0; i < q.size(); ++i) {
    ke_trans += 0.5 * q.mass[i] * norm2(q.velocity[i]);
    ke_rot += 0.5 * q.mass[i] * d * d / 10.0 * norm2(q.angular_velocity[i]);
  }
  // h_surf as the peers define it: mean over 40 x 20 one-diameter columns of the highest centre.
  const int nx = 40, ny = 20;
  std::vector<double> top(nx * ny, 0.0);
  for (std::size_t i = 0; i < q.size(); ++i) {
    double x = q.position[i].x, y = q.position[i].y;
    x -= lx * std::floor(x / lx);
    y -= ly * std::floor(y / ly);
    const int cx = std::min(nx - 1, static_cast<int>(x / d)),
              cy = std::min(ny - 1, static_cast<int>(y / d));
    top[cy * nx + cx] = std::max(top[cy * nx + cx], q.position[i].z);
  }
  double h = 0.0;
  for (double t : top) h += t;
  h /= top.size();
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  nlohmann::json out = {
      {"code", "saltus"},
      {"threads", threads},
      {"pair_lanes", lanes > 0 ? std::min(lanes, pair_kernel_lanes()) : pair_kernel_lanes()},
      {"pair_screen", screen},
      {"order", order},
      {"particles", q.size()},
      {"steps", steps},
      {"loop_seconds", loop},
      {"setup_seconds", setup},
      {"particle_steps_per_second", static_cast<double>(q.size()) * steps / loop},
      {"peak_rss_mb", usage.ru_maxrss / 1024.0},
      {"ke_trans", ke_trans},
      {"ke_rot", ke_rot},
      {"h_surf_d", h / d},
      {"touching_pairs", system.touching_pairs()},
      {"neighbor_pairs", system.neighbors().size()},
      {"rebuilds", system.neighbor_rebuilds()}};
  std::cout << out.dump() << std::endl;
  return 0;
}
