// A compiled C++/OpenMP MPS code, the reference of issue 6's CPU speed target.
//
// It is the same algorithm as mpsjax's "MPS" preset (Koshizuka & Oka 1996; mpsjax/step.py
// with every scheme switch off), step for step, so that the particle-steps per second of
// the two measure the implementations, not the methods:
//
//   1. neighbour list (radius re_lap + skin, cell-linked list, rebuilt when a particle has
//      moved more than skin/2 since the last build: the jax-md criterion);
//   2. predictor, fluid only: u* = u + dt (nu L[u] + g),  r* = r + dt u*
//      (L over non-dummy neighbours within re_lap, (2d/(lambda n0)) sum (u_j - u_i) w);
//   3. collision: approaching non-dummy pairs closer than 0.5 l0,
//      du_i = sum (1+e) mu (u_ij . r_ij) r_ij / r^2, mu = 1/2 (fluid j) or 1 (wall j);
//   4. at r*: PND n* (every neighbour within re_pnd), free surface where
//      n* < 0.97 n0 and the neighbour count within re_lap < 0.85 N0 (and not a dummy);
//   5. PPE  sum_j K_ij (p_i - p_j) + (rho alpha/dt^2) p_i = gamma (rho/dt^2)(n* - n0)/n0
//      over the unknowns (not dummy, not surface), K_ij = (2d/(lambda n0)) w(r_ij, re_lap)
//      over non-dummy j; Jacobi-preconditioned CG from the last step's solution before
//      its clamp (--warm-start solved, mpsjax's start; --warm-start clamped: from the
//      clamped pressure, as before 2026-12-24), stopping at ||b - A p|| <= tol ||b||;
//      negative pressures clamped to 0;
//   6. corrector: u' = -(dt/rho) (d/n0) sum_j (p_j - p_hat_i) r_ij w / r^2 (re_grad,
//      non-dummy j, p_hat_i = min(p_i, p_j)), u = u* + u', r = r* + dt u'.
//
// Weights w(r) = re/r - 1; n0, lambda and N0 are sums over a square lattice of spacing
// l0 (mpsjax/kernels.py lattice_reference). Kinds: 0 fluid, 1 wall, 2 dummy.
//
// Input file: first line "n", then n lines "x y kind". Output: one JSON line of timings
// on stdout, and (with --state FILE) the final x, y, u, v, p of every particle, one line
// each. benchmarks/cpp_reference.py builds it, feeds it an mpsjax scene and checks that
// both codes give the same particles.
//
//   g++ -O3 -march=native -fopenmp -o mps_reference mps_reference.cpp
//   OMP_NUM_THREADS=2 ./mps_reference particles.txt --l0 0.0073 --dt 1e-3 --steps 500

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

constexpr int FLUID = 0, DUMMY = 2;
constexpr double DIM = 2.0;

struct Settings {
  double l0 = 0, dt = 0, rho = 1000.0, g = 9.81, nu = 1.0e-6, gamma = 0.2, alpha = 0.45e-9;
  double re_pnd = 2.1, re_grad = 2.1, re_lap = 3.1, skin = 0.5;  // ratios of l0
  double beta = 0.97, count_beta = 0.85, collision_distance = 0.5, restitution = 0.2;
  double tol = 1e-8;
  bool warm_from_solved = true;  // CG starts from the last solution before the clamp
  int steps = 0, maxiter = 1000;
  std::string input, state;
};

struct Lattice {  // kernel sums over the square lattice of spacing l0
  double n0 = 0, lambda = 0;
  int neighbours = 0;
};

inline double weight(double r, double re) { return r < re ? re / r - 1.0 : 0.0; }

Lattice lattice(double re, double l0) {
  Lattice ref;
  int m = int(std::ceil(re / l0)) + 1;
  double r2w = 0;
  for (int a = -m; a <= m; ++a)
    for (int b = -m; b <= m; ++b) {
      double r = l0 * std::hypot(double(a), double(b));
      if (r > 0 && r < re) {
        double w = weight(r, re);
        ref.n0 += w;
        r2w += r * r * w;
        ref.neighbours += 1;
      }
    }
  ref.lambda = r2w / ref.n0;
  return ref;
}

double now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// Fixed-capacity neighbour lists (the jax-md "Dense" layout: capacity slots per particle).
struct NeighbourList {
  int capacity = 64;
  std::vector<int> count, index;
  std::vector<double> x_built, y_built;
  std::vector<int> cell_start, cell_particles;
  int rebuilds = 0;

  void build(const std::vector<double>& x, const std::vector<double>& y, double radius) {
    const int n = int(x.size());
    double xmin = *std::min_element(x.begin(), x.end()), ymin = *std::min_element(y.begin(), y.end());
    double xmax = *std::max_element(x.begin(), x.end()), ymax = *std::max_element(y.begin(), y.end());
    const int nx = int((xmax - xmin) / radius) + 1, ny = int((ymax - ymin) / radius) + 1;
    std::vector<int> cell(n);
    cell_start.assign(size_t(nx) * ny + 1, 0);
    for (int i = 0; i < n; ++i) {
      int cx = int((x[i] - xmin) / radius), cy = int((y[i] - ymin) / radius);
      cell[i] = cy * nx + cx;
      cell_start[cell[i] + 1] += 1;
    }
    for (size_t c = 0; c + 1 < cell_start.size(); ++c) cell_start[c + 1] += cell_start[c];
    cell_particles.resize(n);
    std::vector<int> fill(cell_start.begin(), cell_start.end() - 1);
    for (int i = 0; i < n; ++i) cell_particles[fill[cell[i]]++] = i;
    const double r2max = radius * radius;
    for (;;) {
      count.assign(n, 0);
      index.assign(size_t(n) * capacity, 0);
      int overflow = 0;
#pragma omp parallel for schedule(static) reduction(max : overflow)
      for (int i = 0; i < n; ++i) {
        int cx = cell[i] % nx, cy = cell[i] / nx, k = 0;
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            int ex = cx + dx, ey = cy + dy;
            if (ex < 0 || ey < 0 || ex >= nx || ey >= ny) continue;
            int c = ey * nx + ex;
            for (int s = cell_start[c]; s < cell_start[c + 1]; ++s) {
              int j = cell_particles[s];
              double rx = x[j] - x[i], ry = y[j] - y[i];
              if (j != i && rx * rx + ry * ry < r2max) {
                if (k < capacity) index[size_t(i) * capacity + k] = j;
                ++k;
              }
            }
          }
        count[i] = std::min(k, capacity);
        overflow = std::max(overflow, k);
      }
      if (overflow <= capacity) break;
      capacity = overflow + overflow / 2;  // grow and redo (as mpsjax reallocates on overflow)
    }
    x_built = x;
    y_built = y;
    rebuilds += 1;
  }

  bool stale(const std::vector<double>& x, const std::vector<double>& y, double skin) const {
    const int n = int(x.size());
    double worst = 0;
#pragma omp parallel for schedule(static) reduction(max : worst)
    for (int i = 0; i < n; ++i) {
      double dx = x[i] - x_built[i], dy = y[i] - y_built[i];
      worst = std::max(worst, dx * dx + dy * dy);
    }
    return worst > 0.25 * skin * skin;
  }
};

struct Solver {
  Settings s;
  int n = 0;
  std::vector<double> x, y, u, v, p, p_solved;
  std::vector<int> kind;
  Lattice ref_pnd, ref_grad, ref_lap;
  NeighbourList nbrs;
  // work arrays
  std::vector<double> xs, ys, us, vs, du, dv, pnd, b, diag, r, z, q, dir;
  std::vector<char> unknown;
  std::vector<int> csr_start, csr_col;
  std::vector<double> csr_val;
  long cg_total = 0;
  int cg_max = 0, step_index = 0;

  explicit Solver(const Settings& settings) : s(settings) {
    std::ifstream in(s.input);
    if (!in) throw std::runtime_error("cannot read " + s.input);
    in >> n;
    x.resize(n); y.resize(n); kind.resize(n);
    for (int i = 0; i < n; ++i) in >> x[i] >> y[i] >> kind[i];
    if (!in) throw std::runtime_error("malformed particle file " + s.input);
    u.assign(n, 0); v.assign(n, 0); p.assign(n, 0); p_solved.assign(n, 0);
    for (auto* a : {&xs, &ys, &us, &vs, &du, &dv, &pnd, &b, &diag, &r, &z, &q, &dir}) a->assign(n, 0);
    unknown.assign(n, 0);
    csr_start.assign(n + 1, 0);
    ref_pnd = lattice(s.re_pnd * s.l0, s.l0);
    ref_grad = lattice(s.re_grad * s.l0, s.l0);
    ref_lap = lattice(s.re_lap * s.l0, s.l0);
  }

  const int* neighbours(int i) const { return &nbrs.index[size_t(i) * nbrs.capacity]; }

  void step() {
    ++step_index;
    const double dt = s.dt, l0 = s.l0;
    const double re_lap = s.re_lap * l0, re_pnd = s.re_pnd * l0, re_grad = s.re_grad * l0;
    if (nbrs.rebuilds == 0 || nbrs.stale(x, y, s.skin * l0)) nbrs.build(x, y, re_lap + s.skin * l0);

    // 2. predictor (viscosity over non-dummy neighbours at r^k, gravity)
    const double c_lap = 2 * DIM / (ref_lap.lambda * ref_lap.n0);
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; ++i) {
      if (kind[i] != FLUID) { xs[i] = x[i]; ys[i] = y[i]; us[i] = u[i]; vs[i] = v[i]; continue; }
      double lu = 0, lv = 0;
      const int* nb = neighbours(i);
      for (int k = 0; k < nbrs.count[i]; ++k) {
        int j = nb[k];
        if (kind[j] == DUMMY) continue;
        double rx = x[j] - x[i], ry = y[j] - y[i], rr = std::sqrt(rx * rx + ry * ry);
        double w = weight(rr, re_lap);
        lu += (u[j] - u[i]) * w;
        lv += (v[j] - v[i]) * w;
      }
      us[i] = u[i] + dt * s.nu * c_lap * lu;
      vs[i] = v[i] + dt * (s.nu * c_lap * lv - s.g);
      xs[i] = x[i] + dt * us[i];
      ys[i] = y[i] + dt * vs[i];
    }

    // 3. collision at r*, all pairs from u* at once
    const double rc = s.collision_distance * l0;
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; ++i) {
      du[i] = dv[i] = 0;
      if (kind[i] != FLUID) continue;
      const int* nb = neighbours(i);
      for (int k = 0; k < nbrs.count[i]; ++k) {
        int j = nb[k];
        if (kind[j] == DUMMY) continue;
        double rx = xs[j] - xs[i], ry = ys[j] - ys[i], r2 = rx * rx + ry * ry;
        if (r2 >= rc * rc) continue;
        double vn = ((us[j] - us[i]) * rx + (vs[j] - vs[i]) * ry) / std::sqrt(r2);
        if (vn >= 0) continue;
        double mu = kind[j] == FLUID ? 0.5 : 1.0;
        double impulse = (1 + s.restitution) * mu * vn / std::sqrt(r2);
        du[i] += impulse * rx;
        dv[i] += impulse * ry;
      }
    }
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; ++i) {
      us[i] += du[i]; vs[i] += dv[i];
      xs[i] += dt * du[i]; ys[i] += dt * dv[i];
    }

    if (nbrs.stale(xs, ys, s.skin * l0)) nbrs.build(xs, ys, re_lap + s.skin * l0);  // as mpsjax: again at r*

    // 4. PND, free surface and the PPE rows at r*
    const double n0 = ref_pnd.n0, shift = s.rho * s.alpha / (dt * dt);
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; ++i) {
      const int* nb = neighbours(i);
      double density = 0, k_sum = 0;
      int within = 0;
      for (int k = 0; k < nbrs.count[i]; ++k) {
        int j = nb[k];
        double rx = xs[j] - xs[i], ry = ys[j] - ys[i], rr = std::sqrt(rx * rx + ry * ry);
        if (rr < re_lap) within += 1;
        density += weight(rr, re_pnd);
        if (kind[j] != DUMMY) k_sum += c_lap * weight(rr, re_lap);
      }
      pnd[i] = density;
      bool surface = density < s.beta * n0 && within < s.count_beta * ref_lap.neighbours && kind[i] != DUMMY;
      unknown[i] = kind[i] != DUMMY && !surface;
      diag[i] = unknown[i] ? k_sum + shift : 1.0;
      b[i] = unknown[i] ? s.gamma * (s.rho / (dt * dt)) * (density - n0) / n0 : 0.0;
    }
    // couplings K_ij between unknowns (CSR)
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; ++i) {
      int m = 0;
      if (unknown[i]) {
        const int* nb = neighbours(i);
        for (int k = 0; k < nbrs.count[i]; ++k) m += unknown[nb[k]];
      }
      csr_start[i + 1] = m;
    }
    for (int i = 0; i < n; ++i) csr_start[i + 1] += csr_start[i];
    csr_col.resize(csr_start[n]);
    csr_val.resize(csr_start[n]);
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; ++i) {
      if (!unknown[i]) continue;
      int e = csr_start[i];
      const int* nb = neighbours(i);
      for (int k = 0; k < nbrs.count[i]; ++k) {
        int j = nb[k];
        if (!unknown[j]) continue;
        double rx = xs[j] - xs[i], ry = ys[j] - ys[i];
        csr_col[e] = j;
        csr_val[e] = c_lap * weight(std::sqrt(rx * rx + ry * ry), re_lap);
        ++e;
      }
    }
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; ++i) p[i] = unknown[i] ? (s.warm_from_solved ? p_solved[i] : p[i]) : 0.0;
    int its = conjugate_gradients();
    cg_total += its;
    cg_max = std::max(cg_max, its);
    if (s.warm_from_solved) p_solved = p;

    // 6. corrector: p_min gradient of the clamped pressure over non-dummy neighbours
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; ++i) p[i] = unknown[i] ? std::max(p[i], 0.0) : 0.0;
    const double c_grad = DIM / ref_grad.n0;
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; ++i) {
      if (kind[i] != FLUID) { x[i] = xs[i]; y[i] = ys[i]; u[i] = us[i]; v[i] = vs[i]; continue; }
      const int* nb = neighbours(i);
      double p_hat = p[i];
      for (int k = 0; k < nbrs.count[i]; ++k) {
        int j = nb[k];
        if (kind[j] == DUMMY) continue;
        double rx = xs[j] - xs[i], ry = ys[j] - ys[i];
        if (rx * rx + ry * ry < re_grad * re_grad) p_hat = std::min(p_hat, p[j]);
      }
      double gx = 0, gy = 0;
      for (int k = 0; k < nbrs.count[i]; ++k) {
        int j = nb[k];
        if (kind[j] == DUMMY) continue;
        double rx = xs[j] - xs[i], ry = ys[j] - ys[i], r2 = rx * rx + ry * ry;
        if (r2 >= re_grad * re_grad) continue;
        double c = (p[j] - p_hat) * weight(std::sqrt(r2), re_grad) / r2;
        gx += c * rx;
        gy += c * ry;
      }
      double cu = -(dt / s.rho) * c_grad * gx, cv = -(dt / s.rho) * c_grad * gy;
      u[i] = us[i] + cu; v[i] = vs[i] + cv;
      x[i] = xs[i] + dt * cu; y[i] = ys[i] + dt * cv;
    }
  }

  void apply(const std::vector<double>& in, std::vector<double>& out) const {
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; ++i) {
      double acc = diag[i] * in[i];
      for (int e = csr_start[i]; e < csr_start[i + 1]; ++e) acc -= csr_val[e] * in[csr_col[e]];
      out[i] = acc;
    }
  }

  // Jacobi-preconditioned CG on A p = b from the p it is given.
  int conjugate_gradients() {
    double bb = 0;
#pragma omp parallel for schedule(static) reduction(+ : bb)
    for (int i = 0; i < n; ++i) bb += b[i] * b[i];
    const double threshold2 = s.tol * s.tol * std::max(bb, 1e-300);
    apply(p, q);
    double rz = 0, rr = 0;
#pragma omp parallel for schedule(static) reduction(+ : rz, rr)
    for (int i = 0; i < n; ++i) {
      r[i] = b[i] - q[i];
      z[i] = r[i] / diag[i];
      dir[i] = z[i];
      rz += r[i] * z[i];
      rr += r[i] * r[i];
    }
    int k = 0;
    while (rr > threshold2 && k < s.maxiter) {
      apply(dir, q);
      double dq = 0;
#pragma omp parallel for schedule(static) reduction(+ : dq)
      for (int i = 0; i < n; ++i) dq += dir[i] * q[i];
      const double a = rz / dq;
      double rz_new = 0;
      rr = 0;
#pragma omp parallel for schedule(static) reduction(+ : rz_new, rr)
      for (int i = 0; i < n; ++i) {
        p[i] += a * dir[i];
        r[i] -= a * q[i];
        z[i] = r[i] / diag[i];
        rz_new += r[i] * z[i];
        rr += r[i] * r[i];
      }
      const double beta = rz_new / rz;
      rz = rz_new;
#pragma omp parallel for schedule(static)
      for (int i = 0; i < n; ++i) dir[i] = z[i] + beta * dir[i];
      ++k;
    }
    if (rr > threshold2) {
      std::fprintf(stderr, "CG did not converge in %d iterations at step %d (t = %g s)\n", k, step_index,
                   step_index * s.dt);
      std::exit(3);
    }
    return k;
  }
};

Settings parse(int argc, char** argv) {
  Settings s;
  if (argc < 2) throw std::runtime_error("usage: mps_reference PARTICLES --l0 M --dt S --steps N [--state FILE] [--warm-start solved|clamped]");
  s.input = argv[1];
  for (int a = 2; a + 1 < argc; a += 2) {
    std::string key = argv[a];
    const char* val = argv[a + 1];
    if (key == "--l0") s.l0 = std::atof(val);
    else if (key == "--dt") s.dt = std::atof(val);
    else if (key == "--steps") s.steps = std::atoi(val);
    else if (key == "--tol") s.tol = std::atof(val);
    else if (key == "--state") s.state = val;
    else if (key == "--warm-start") {
      if (std::strcmp(val, "solved") != 0 && std::strcmp(val, "clamped") != 0)
        throw std::runtime_error("--warm-start must be solved or clamped");
      s.warm_from_solved = std::strcmp(val, "solved") == 0;
    }
    else throw std::runtime_error("unknown option " + key);
  }
  if (!(s.l0 > 0)) throw std::runtime_error("--l0 must be > 0");
  if (!(s.dt > 0)) throw std::runtime_error("--dt must be > 0");
  if (s.steps < 1) throw std::runtime_error("--steps must be >= 1");
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    Settings settings = parse(argc, argv);
    Solver solver(settings);
    double t0 = now();
    solver.step();  // first step (first neighbour build, first allocation) timed apart
    double t1 = now();
    for (int k = 1; k < settings.steps; ++k) solver.step();
    double t2 = now();
    for (int i = 0; i < solver.n; ++i)
      if (!std::isfinite(solver.x[i]) || !std::isfinite(solver.y[i])) {
        std::fprintf(stderr, "non-finite position of particle %d\n", i);
        return 4;
      }
    const int timed = settings.steps - 1;
    std::printf(
        "{\"particles\": %d, \"steps\": %d, \"threads\": %d, \"first_step_s\": %.6f, \"run_time_s\": %.6f, "
        "\"particle_steps_per_second\": %.6g, \"ms_per_step\": %.6g, \"cg_iterations_mean\": %.4f, "
        "\"cg_iterations_max\": %d, \"neighbour_rebuilds\": %d, \"neighbour_capacity\": %d, \"warm_start\": \"%s\"}\n",
        solver.n, settings.steps, omp_get_max_threads(), t1 - t0, t2 - t1,
        timed > 0 ? double(solver.n) * timed / (t2 - t1) : 0.0, timed > 0 ? 1e3 * (t2 - t1) / timed : 0.0,
        double(solver.cg_total) / settings.steps, solver.cg_max, solver.nbrs.rebuilds, solver.nbrs.capacity,
        settings.warm_from_solved ? "solved" : "clamped");
    if (!settings.state.empty()) {
      FILE* f = std::fopen(settings.state.c_str(), "w");
      if (!f) throw std::runtime_error("cannot write " + settings.state);
      for (int i = 0; i < solver.n; ++i)
        std::fprintf(f, "%.17g %.17g %.17g %.17g %.17g\n", solver.x[i], solver.y[i], solver.u[i], solver.v[i],
                     solver.p[i]);
      std::fclose(f);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "mps_reference: %s\n", e.what());
    return 2;
  }
  return 0;
}
