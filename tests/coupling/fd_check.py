"""The Jacobian check shared by the coupled tests: every block against central
differences of the coupled residual."""

import numpy as np


def block_errors(pb, x, ctx, scale: dict, drop=(), eps: float = 1e-5) -> dict:
    """{(row, col): ||J_rc v_c - (R_r(x + eps v_c) - R_r(x - eps v_c)) / (2 eps)|| / scale}
    for a random direction v_c of size ``scale[col]`` in each block (``drop``: blocks left
    out of J, the negative controls)."""
    rng = np.random.default_rng(7)
    K = pb.jacobian(x, ctx, pb.names, pb.names, drop=drop)
    out = {}
    for c in pb.names:
        v = np.zeros_like(x)
        sl = pb.layout.slice(c)
        v[sl] = scale[c] * rng.standard_normal(sl.stop - sl.start)
        Rp, Rm = pb.residual(x + eps * v, ctx), pb.residual(x - eps * v, ctx)
        Kv = K @ v
        for r in pb.names:
            fd = (Rp[r] - Rm[r]) / (2 * eps)
            an = Kv[pb.layout.slice(r)]
            size = max(np.linalg.norm(fd), np.linalg.norm(an))
            out[r, c] = np.linalg.norm(fd - an) / size if size > 0 else 0.0
    return out
