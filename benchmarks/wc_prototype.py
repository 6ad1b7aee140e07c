"""An experiment for the weakly compressible issue (46), not the WC step: a Hamiltonian
weakly compressible MPS on the standing wave, to see where an explicit, energy-conserving
step puts the wave's energy.

    dn_i/dt = (D u)_i = sum_j (w'/r) r_ij . (u_j - u_i)      (the HS rate: continuity)
    p_i = rho c0^2 (n_i - n0) / (kappa n0)                  (linear EOS in the volumetric strain)
    du_i/dt = -(1/rho) (G p)_i + nu L[u]_i + g,  G = D^T / (kappa n0)   (the pair force (p_i + p_j) w'/r r_ij)

``G`` is the adjoint of ``D`` (mpsjax.operators.variational_gradient), so the semi-discrete
system conserves E_k + E_p + E_el with E_el = sum_i V0 p_i^2 / (2 rho c0^2) over every
particle; walls and dummies are fixed and carry n and p by the same continuity equation (a
dynamic boundary). Kick-drift-kick: u+ = u + dt/2 a; n += dt D(r + dt/2 u+) u+; r += dt u+;
u = u+ + dt/2 a(r, n). Start: n from the hydrostatic pressure. No density diffusion by
default (``delta`` adds delta l0 c0 L[n - n_H] between fluid particles, ``n_H`` the hydrostatic value
at the particle's depth; applied to walls and dummies too, it blew up at 2.8 s).

    python benchmarks/wc_prototype.py t_end=10 [kernel=wendland6 lattice=hex re_pnd=3.1 dx=0.02 delta=0]

Appends a row to benchmarks/results/wc_prototype.json.
"""
import os, sys, time, math
import jax, jax.numpy as jnp, numpy as np
jax.config.update("jax_enable_x64", True)
import mpsjax
from mpsjax import operators, kernels, diagnostics
from mpsjax.step import Model
from mpsjax.operators import FLUID, DUMMY
from mpsjax.schemes import shifting

def run(scene_name="standing-wave", dx=0.02, t_end=2.5, cfl=0.2, c_factor=10.0, delta=0.0, kernel="wendland",
        re_pnd=2.1, lattice="square", viscosity=1e-6, chunk=100, gc=0.0, shift=0.0, amplitude=None, depth=None,
        length=None, mode=None, form="sum"):
    options = {k: v for k, v in (("amplitude", amplitude), ("depth", depth), ("length", length),
                                 ("mode", None if mode is None else int(mode))) if v is not None}
    scene = mpsjax.scenes.build(scene_name, dx=dx, lattice=lattice, **options)
    cfg = mpsjax.Config(schemes=mpsjax.Schemes.parse("EC", kernel=kernel), dt=1e-3, re_pnd=re_pnd, re_grad=re_pnd, capacity_multiplier=2.0)
    model = Model.build(scene, cfg)
    l0, rho, g = scene.l0, scene.rho, scene.g
    H = float(scene.info.get("depth", scene.info.get("surface_height")))
    c0 = c_factor * math.sqrt(g * H)
    K = rho * c0**2
    kn0 = model.ref_pnd.kappa * model.ref_pnd.n0
    n0 = model.ref_pnd.n0
    V0 = scene.particle_mass / rho
    re = re_pnd * l0
    rel = cfg.re_lap * l0
    dt = cfl * l0 / c0
    kind = jnp.asarray(scene.kind); fluid = kind == FLUID; fl2 = fluid[:, None]
    pos = jnp.asarray(scene.position); vel = jnp.asarray(scene.velocity)
    y_surface = float(scene.info.get("surface_height", H))
    p_h = rho * g * jnp.maximum(y_surface - pos[:, 1], 0.0)
    n = n0 * (1 + p_h / K)  # p = K (n - n0) / (kappa n0)  -> n = n0 (1 + kappa p / K)
    n = n0 * (1 + model.ref_pnd.kappa * p_h / K)
    nbrs = model.allocate(model.initial_state(scene))
    gravity = jnp.asarray([0.0, -g])

    def pressure(n):
        return K * (n - n0) / kn0

    def accel(pos, vel, n, idx):
        pr = operators.pairs(pos, idx)
        c = pr.kernel(kernel, re, kernels.weight_derivative_over_r)
        if gc:  # pair-averaged correction matrices (B_i + B_j)/2, B = M^-1, M = -(1/(kappa n0)) sum c r (x) r
            m = -jnp.einsum("nm,nmi,nmj->nij", c, pr.dx, pr.dx) / kn0
            det = m[:, 0, 0] * m[:, 1, 1] - m[:, 0, 1] * m[:, 1, 0]
            ok = fluid & (det > 0.3)  # sparse neighbourhoods (the surface) keep the plain form, as GC does
            b = jnp.linalg.inv(jnp.where(ok[:, None, None], m, jnp.eye(2)))
            bij = 0.5 * (b[:, None] + b[pr.j])
            p = pressure(n)
            pair = c * (p[:, None] + pr.gather(p))
            gp = -jnp.einsum("nm,nmij,nmj->ni", pair, bij, pr.dx) / kn0
        elif form == "difference":  # -(1/(kappa n0)) sum (w'/r)(p_j - p_i) r_ij: exact for linear p
            p = pressure(n)
            gp = -operators.slot_sum((c * (pr.gather(p) - p[:, None]))[..., None] * pr.dx) / kn0
        elif form == "hydro":  # the pair force on p - rho g (H - y); its analytic gradient cancels gravity
            gp = operators.variational_gradient(pr, pressure(n) - rho * g * (y_surface - pos[:, 1]), c, kn0)
            gp = gp + rho * gravity  # grad p_H = rho (0, -g)
        else:
            gp = operators.variational_gradient(pr, pressure(n), c, kn0)
        wv = pr.kernel(kernel, rel, kernels.weight, (kind != DUMMY)[pr.j])
        lap = operators.laplacian(pr, vel, wv, model.ref_lap.n0, model.ref_lap.lam)
        return jnp.where(fl2, -gp / rho + viscosity * lap + gravity, 0.0)

    def rate(pos, vel, n, idx):
        pr = operators.pairs(pos, idx)
        c = pr.kernel(kernel, re, kernels.weight_derivative_over_r)
        r = operators.density_rate(pr, vel, c)
        if delta:
            w = pr.kernel(kernel, rel, kernels.weight, fluid[pr.j])  # between fluid particles only
            # diffusion of the dynamic part (n minus its hydrostatic value at the particle's depth)
            nh = n0 * (1 + model.ref_pnd.kappa * rho * g * jnp.maximum(y_surface - pos[:, 1], 0.0) / K)
            r = r + jnp.where(fluid, delta * l0 * c0 * operators.laplacian(pr, n - nh, w, model.ref_lap.n0,
                                                                            model.ref_lap.lam), 0.0)
        return r

    def energies(pos, vel, n):
        ek = 0.5 * scene.particle_mass * jnp.sum(jnp.where(fl2, vel**2, 0.0))
        ep = scene.particle_mass * g * jnp.sum(jnp.where(fluid, pos[:, 1], 0.0))
        eel = jnp.sum(V0 * pressure(n)**2 / (2 * K))
        return ek, ep, eel

    gauge = model.gauges[0] if model.gauges else None

    def one(carry, _):
        pos, vel, n, a, nb = carry
        nb = model.search.update(pos, nb)
        uh = vel + 0.5 * dt * a
        mid = jnp.where(fl2, pos + 0.5 * dt * uh, pos)
        n = n + dt * rate(mid, uh, n, nb.idx)
        pos = jnp.where(fl2, pos + dt * uh, pos)
        if shift:  # Fickian shifting of mpsjax.schemes.shifting (D = A l0 |u| dt), tangential at the surface
            pr = operators.pairs(pos, nb.idx)
            nsum = operators.number_density(pr.kernel(kernel, re, kernels.weight))
            surface = (nsum < 0.97 * model.ref_pnd.n0) & fluid
            move, du = shifting.shift(pr, uh, kind, surface, shift, dt, kernel=kernel, l0=l0, re_pnd=re, re_lap=rel,
                                      re_grad=re, n0_pnd=model.ref_pnd.n0, n0_grad=model.ref_pnd.n0, shifting_max=0.1)
            pos = pos + move
            uh = uh + du
        a = accel(pos, uh, n, nb.idx)
        vel = jnp.where(fl2, uh + 0.5 * dt * a, vel)
        ek, ep, eel = energies(pos, vel, n)
        eta = diagnostics.surface_height(pos, fluid, l0, gauge.x, jnp.arange(gauge.y_lo, gauge.y_hi + 1e-12, 0.5 * l0), gauge.normalisation) - gauge.reference
        return (pos, vel, n, a, nb), (ek, ep, eel, eta, nb.did_buffer_overflow)

    scan = jax.jit(lambda carry: jax.lax.scan(one, carry, None, length=chunk))
    a = accel(pos, vel, n, model.search.update(pos, nbrs).idx)
    carry = (pos, vel, n, a, nbrs)
    steps = int(round(t_end / dt / chunk))
    out = []
    t0 = time.perf_counter()
    for k in range(steps):
        carry, rec = scan(carry)
        out.append([np.asarray(x) for x in rec])
        if bool(np.any(out[-1][4])) or not np.all(np.isfinite(out[-1][0])):
            print("overflow" if bool(np.any(out[-1][4])) else "nonfinite", "at chunk", k); break
    wall = time.perf_counter() - t0
    ek, ep, eel, eta = [np.concatenate([o[i] for o in out]) for i in range(4)]
    t = dt * np.arange(1, len(ek) + 1)
    return dict(scene=scene, t=t, ek=ek, ep=ep, eel=eel, eta=eta, dt=dt, c0=c0, wall=wall, gauge=gauge.name, n_particles=scene.n)

if __name__ == "__main__":
    import json
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from common import RESULTS, begin, write_result
    out_path = os.path.join(RESULTS, "wc_prototype.json")
    rows = begin(out_path).get("rows", [])
    args = dict(a.split("=") for a in sys.argv[1:])
    conv = {k: (float(v) if k not in ("scene_name", "kernel", "lattice", "form") else v) for k, v in args.items()}
    if "chunk" in conv: conv["chunk"] = int(conv["chunk"])
    r = run(**conv)
    e = r["ek"] + r["ep"] + r["eel"]
    eta = r["eta"]; t = r["t"]
    # amplitude per period window
    d = float(conv.get("depth", 0.5))
    T = 2*np.pi/np.sqrt(9.81*2*np.pi*np.tanh(2*np.pi*d))  # mode 2, L 1: k = 2 pi
    amp = [np.max(np.abs(eta[(t > k*T) & (t <= (k+1)*T)])) for k in range(int(t[-1] / T))]
    row = (dict(args=args, dt=r["dt"], c0=r["c0"], wall=r["wall"], particles=r["n_particles"], steps=len(t), gauge=r["gauge"],
        E_total_change=float(e[-1]-e[0]), ek_max=float(r["ek"].max()),
        ek_last_period_mean=float(np.mean(r["ek"][t > t[-1]-T])), eel_change_last=float(np.mean(r["eel"][t > t[-1]-T]) - r["eel"][0]), ep_change_last=float(np.mean(r["ep"][t > t[-1]-T]) - r["ep"][0]), amp_per_period=[round(float(a),5) for a in amp]))
    # the wave's energy at t = 0 (all potential) and, for a standing wave whose time-mean E_p
    # is E_w / 2, what the last period's mean E_p leaves of it
    ew0 = float(r["ep"][0] - r["scene"].info["potential_still"])
    row.update(wave_energy_start=ew0, wave_energy_estimate_last_period=2 * (row["ep_change_last"] + ew0))
    print(json.dumps(row))
    write_result(out_path, {"rows": rows + [row]})
