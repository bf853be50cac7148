"""Decision support, not part of the package: how fast would a compiled step be?

Most of ``World.step``'s per-UAV pipeline (governor, plant, sensors, detector, both filters, the
covariance, the virtual target and most of the reward) written as one numba kernel, timed against
the numpy ``World.step`` in the same process. It omits the detection bookkeeping (escape times),
the disagreement term, the costs and the episode flags, so it flatters the kernel; the noise is
drawn by numpy exactly as in the world. It duplicates physics on purpose and is not tested for
equality with the world: it only sizes the gain. Needs ``pip install numba`` (not a dependency).

    python benchmarks/numba_prototype.py
"""

import json
import timeit
from pathlib import Path

import numba as nb
import numpy as np
from step_profile import warm_world  # same warm-up as the step profile

OUT = Path(__file__).parent / "results"


@nb.njit(cache=False, fastmath=False)
def kernel(
    r,
    v,
    rh,
    vh,
    rg,
    vg,
    Pa,
    Pb,
    Pc,
    S,
    alarm,
    s,
    z_in,
    u_cmd,
    noise,
    coef,
    xa,
    reff,
    bias,
    dt,
    vmax,
    umax,
    qr,
    qv,
    sg,
    si,
    kappa,
    thr,
    delta,
    krg,
    kvg,
    rho,
    out_rew,
    g,
):
    E, N = s.shape
    for e in range(E):
        for i in range(N):
            # governor
            ux, uy = u_cmd[e, i, 0], u_cmd[e, i, 1]
            n = np.sqrt(ux * ux + uy * uy)
            sc = umax / max(n, umax)
            ux *= sc
            uy *= sc
            wx, wy = v[0, e, i] + dt * ux, v[1, e, i] + dt * uy
            n = np.sqrt(wx * wx + wy * wy)
            sc = vmax / max(n, vmax)
            wx *= sc
            wy *= sc
            ux, uy = (wx - v[0, e, i]) / dt, (wy - v[1, e, i]) / dt
            n = np.sqrt(ux * ux + uy * uy)
            sc = umax / max(n, umax)
            ux *= sc
            uy *= sc
            s_new = min(s[e, i] + z_in[e, i], 1.0)
            prog = s_new - s[e, i]
            s[e, i] = s_new
            dx = r[0, e, i] - xa[e, 0]
            dy = r[1, e, i] - xa[e, 1]
            inside = dx * dx + dy * dy <= reff[e] * reff[e]
            a, b, c = Pa[e, i], Pb[e, i], Pc[e, i]
            beta = b + dt * c
            alpha = a + dt * (b + beta)
            Pd = alpha + qr + sg
            stat = 0.0
            kr = 0.0
            kv = 0.0
            # first pass: plant, sensors, innovation, detector (both axes)
            vp0 = v[0, e, i]
            vp1 = v[1, e, i]
            r[0, e, i] = r[0, e, i] + dt * vp0 + noise[e, i, 0]
            r[1, e, i] = r[1, e, i] + dt * vp1 + noise[e, i, 1]
            v[0, e, i] = vp0 + dt * ux + noise[e, i, 2]
            v[1, e, i] = vp1 + dt * uy + noise[e, i, 3]
            d0 = bias[e, 0] if inside else 0.0
            d1 = bias[e, 1] if inside else 0.0
            yG0 = r[0, e, i] + d0 + noise[e, i, 4]
            yG1 = r[1, e, i] + d1 + noise[e, i, 5]
            iI0 = (v[0, e, i] - vp0 + noise[e, i, 6]) - dt * ux
            iI1 = (v[1, e, i] - vp1 + noise[e, i, 7]) - dt * uy
            rp0 = rh[0, e, i] + dt * vh[0, e, i]
            rp1 = rh[1, e, i] + dt * vh[1, e, i]
            vq0 = vh[0, e, i] + dt * ux
            vq1 = vh[1, e, i] + dt * uy
            dh0 = yG0 - rp0
            dh1 = yG1 - rp1
            stat = (dh0 * dh0 + dh1 * dh1) / Pd
            S[e, i] = delta * S[e, i] + stat
            al = S[e, i] > thr
            alarm[e, i] = al
            gam = 0.0 if al else 1.0
            m = gam * (alpha + qr)
            inv = 1.0 / (m + sg)
            kr = m * inv
            kv = gam * beta * inv
            rh[0, e, i] = rp0 + kr * dh0
            rh[1, e, i] = rp1 + kr * dh1
            vh[0, e, i] = vq0 + kv * dh0 + kappa * iI0
            vh[1, e, i] = vq1 + kv * dh1 + kappa * iI1
            rpg0 = rg[0, e, i] + dt * vg[0, e, i]
            rpg1 = rg[1, e, i] + dt * vg[1, e, i]
            vpg0 = vg[0, e, i] + dt * ux
            vpg1 = vg[1, e, i] + dt * uy
            dg0 = yG0 - rpg0
            dg1 = yG1 - rpg1
            rg[0, e, i] = rpg0 + krg * dg0
            rg[1, e, i] = rpg1 + krg * dg1
            vg[0, e, i] = vpg0 + kvg * dg0 + kappa * iI0
            vg[1, e, i] = vpg1 + kvg * dg1 + kappa * iI1
            mm = alpha + qr
            ee = 1.0 - kr
            kg = kr * sg
            Pa[e, i] = ee * ee * mm + kr * kg
            Pb[e, i] = ee * (beta - kv * mm) + kv * kg
            Pc[e, i] = c + kv * (kv * (mm + sg) - 2.0 * beta) + ((1.0 - kappa) ** 2 * qv + kappa**2 * si)
            # target and reward (tracking + progress + effort; disagreement omitted here)
            sv = s_new
            tx = coef[0, 0, e, i] + sv * (coef[1, 0, e, i] + sv * (coef[2, 0, e, i] + sv * coef[3, 0, e, i]))
            ty = coef[0, 1, e, i] + sv * (coef[1, 1, e, i] + sv * (coef[2, 1, e, i] + sv * coef[3, 1, e, i]))
            g[0, e, i] = tx
            g[1, e, i] = ty
            te = np.sqrt((tx - r[0, e, i]) ** 2 + (ty - r[1, e, i]) ** 2)
            out_rew[e, i] = min(prog, rho) / rho - 0.01 * te - 0.01 * (ux * ux + uy * uy) / (umax * umax)


def run(E):
    w, u, z = warm_world(E)
    c = w.config
    st = [x.copy() for x in (w.r, w.v, w.r_hat, w.v_hat, w.r_gps, w.v_gps)]
    P = [w.Pa[0].copy(), w.Pb[0].copy(), w.Pc[0].copy()]
    S, alarm, s = w.S.copy(), w.alarm.copy(), w.s.copy()
    rew, g = np.zeros((E, 3)), np.zeros((2, E, 3))
    uc = np.ascontiguousarray(u)
    krg, kvg = w.K_gps[-1][0, 0], w.K_gps[-1][1, 0]

    def nb_step():
        noise = w.rng.standard_normal((E, 3, 8)) * w.noise_scale[:, 0, 0]
        kernel(
            *st,
            *P,
            S,
            alarm,
            s,
            z,
            uc,
            noise,
            w.coef,
            w.attacker,
            w.r_effect,
            w.bias,
            c.dt,
            c.v_max,
            c.u_max,
            float(w.q_r[0, 0, 0]),
            float(w.q_v[0, 0, 0]),
            float(w.sigma_G[0, 0, 0]),
            float(w.sigma_I[0, 0, 0]),
            float(w.kappa[0, 0, 0]),
            w.threshold,
            c.delta,
            krg,
            kvg,
            c.rho,
            rew,
            g,
        )

    nb_step()
    n = 100 if E > 1 else 2000
    tn = min(timeit.repeat(nb_step, number=n, repeat=7)) / n * 1e6
    tw = min(timeit.repeat(lambda: w.step(u, z), number=n, repeat=7)) / n * 1e6
    tr = min(timeit.repeat(lambda: w.rng.standard_normal((E, 3, 8)), number=n, repeat=7)) / n * 1e6
    print(
        f"E={E}: numba kernel step {tn:.1f} us (noise draw {tr:.1f} us of it), numpy World.step {tw:.1f} us, ratio {tw / tn:.1f}x"
    )
    return {"numba_step_us": tn, "noise_draw_us": tr, "numpy_world_step_us": tw, "ratio": tw / tn}


if __name__ == "__main__":
    res = {str(E): run(E) for E in (1, 1024)}
    OUT.mkdir(exist_ok=True)
    (OUT / "numba_prototype.json").write_text(json.dumps(res, indent=2))
