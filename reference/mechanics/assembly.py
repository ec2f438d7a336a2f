"""Assembly of the summed momentum balance: a batched numpy kernel and a scikit-fem reference.

The kernel uses scikit-fem only for basis values, gradients, quadrature weights and the
element dof map; the integrand (``reference.mechanics.fbar``) runs over all elements at
once, in chunks. Dofs are interleaved, dof = dim * scalar_dof + component (as scikit-fem's
``ElementVector``). Per element, with B_p[m] = dF_p/dU_m at quadrature point p:

    R_e[m]    = sum_p S_p : B_p[m]
    K_e[m, n] = sum_p B_p[m] : diag_p : B_p[n] + sum_t (B^T left_t)[p, m] C_t[p, r] (B^T right_t)[r, n]

3D: B_p[a*3 + i]_kL = delta_ik dN_a/dX_L. Axisymmetric (components (r, z), F in the basis
(e_r, e_z, e_theta)): B_p[a*2 + i]_kL = delta_ik dN_a/dX_L for k, L in {r, z}, plus
B_p[a*2 + 0]_theta,theta = N_a / R (the hoop term), and the measure R dR dZ.

B is mostly zeros, so the kernel never forms it: :meth:`MechanicsAssembler.apply_Bt`
computes sum_x B_p[x, m] V_p[x, ...] from the gradients dN_a/dX_L (and N_a / R) alone, and
the tangent is two such products, K_e = sum_p B_p^T (B_p^T diag_p^T)^T (about 3x fewer
flops than the dense triple product, no (e, q, 9, m) array). In 3D the block-diagonal part
is two batched matrix products instead (per point over L, then per element over the
points and J together: :meth:`MechanicsAssembler._diag_matrices_3d`), and the low-rank
couplings of every term one product over (term, point), with B^T of each distinct vector
computed once. The global matrix is assembled
into a :class:`~reference.fem.assembly.SparsityPattern` computed once per assembler (one
``np.bincount`` per Jacobian, no COO -> CSR conversion). The original dense-B kernel and the
COO assembly are kept (``kernel = "dense"``, ``sparse_assembly = "coo"``) as readable
cross-checks and for the benchmark's old-vs-new comparison; a subclass that overrides
:meth:`MechanicsAssembler.B` (the negative controls in the tests) gets the dense kernel,
which uses its B.

:func:`reference_residual` and :func:`reference_tangent` are the same weak form written as
scikit-fem ``LinearForm`` / ``BilinearForm`` (readable, slow); the tests hold the kernel
against them.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import skfem

from reference.fem.assembly import SparsityPattern
from reference.fem.axes import from_batch, to_batch
from reference.fem.spaces import element_for
from reference.mechanics.fbar import ElementTangent, projection_operator
from reference.mechanics.kinematics import deformation_gradient

DEFAULT_INTORDER = {1: 3, 2: 5}   # Gauss 2 and 3 points per direction: exact for the mass matrix
# elements per batch: 512 keeps the (e, q, 9, 9) tangent temporaries of a Q1 hexahedron batch
# within a few MB (measured ~15% faster Jacobians than 4096 on the 3840-element cylinder)
DEFAULT_CHUNK = 512
KERNELS = ("structured", "dense")
SPARSE_ASSEMBLIES = ("pattern", "coo")


class MechanicsAssembler:
    """Quadrature data and the batched residual/tangent kernel of one mesh and order.

    Parameters
    ----------
    mesh : skfem.MeshQuad (axisymmetric) or skfem.MeshHex (3D).
    geometry : ``"axisymmetric"`` or ``"3d"``.
    order : 1 (Q1) or 2 (Q2).
    intorder : quadrature degree (default 3 for Q1, 5 for Q2).
    fbar : build the dilatation projector (Q1: element mean; Q2: linear discontinuous).
    chunk : elements per batch of the kernel.

    Attributes ``kernel`` (``"structured"`` or ``"dense"``) and ``sparse_assembly``
    (``"pattern"`` or ``"coo"``) select the implementation; the defaults are the fast ones,
    the others the original code paths, identical to round-off.
    """

    hoop_sign = 1.0   # -1 only in negative controls (a flipped hoop term)
    kernel = "structured"
    sparse_assembly = "pattern"

    def __init__(self, mesh, geometry: str, order: int, *, intorder: int | None = None,
                 fbar: bool = True, chunk: int = DEFAULT_CHUNK):
        if geometry not in ("axisymmetric", "3d"):
            raise ValueError(f"geometry must be 'axisymmetric' or '3d', got {geometry!r}")
        if order not in (1, 2):
            raise ValueError(f"order must be 1 or 2, got {order!r}")
        dim = mesh.p.shape[0]
        if (geometry == "3d") != (dim == 3):
            raise ValueError(f"geometry {geometry!r} needs a {'3D' if geometry == '3d' else '2D'}"
                             f" mesh, got dimension {dim}")
        self.mesh, self.geometry, self.order, self.dim = mesh, geometry, order, dim
        self.intorder = intorder or DEFAULT_INTORDER[order]
        self.basis = skfem.Basis(mesh, element_for(mesh, order), intorder=self.intorder)
        b = self.basis
        self.X = np.asarray(b.mapping.F(b.X))                       # (dim, e, q)
        self.N = np.stack([np.asarray(phi[0]) for phi in b.basis], axis=-1)  # (e, q, a)
        self.G = np.stack([phi[0].grad for phi in b.basis], axis=-1)   # (dim, e, q, a)
        self.G = np.moveaxis(self.G, 0, -1)                              # (e, q, a, dim)
        self.w = np.asarray(b.dx, dtype=float).copy()                  # (e, q)
        if geometry == "axisymmetric":
            if np.any(self.X[0] <= 0.0):
                raise ValueError("axisymmetric mesh: quadrature points must have r > 0")
            self.w *= self.X[0]
        sdofs = b.element_dofs                                          # (a, e)
        self.edofs = (dim * sdofs.T[:, :, None] + np.arange(dim)).reshape(sdofs.shape[1], -1)
        self.n_dofs = dim * b.N
        self.n_elements, self.n_points = self.w.shape
        self.chunk = int(chunk)
        self.Pm = self._projector() if fbar else None
        self._pattern: SparsityPattern | None = None
        self._coo_index: tuple[np.ndarray, np.ndarray] | None = None

    # ---------------------------------------------------------------- setup
    def _projector(self) -> np.ndarray:
        """Projector onto span{1} (Q1) or span{1, X - X_e} (Q2), per element (e, q, q)."""
        w = self.w
        if self.order == 1:
            phi = np.ones(w.shape + (1,))
        else:
            Xe = np.einsum("deq,eq->de", self.X, w) / w.sum(axis=1)
            h = np.max(np.ptp(self.mesh.p[:, self.mesh.t], axis=1), axis=0)    # (e,)
            d = (self.X - Xe[:, :, None]) / h[None, :, None]
            phi = np.concatenate([np.ones(w.shape + (1,)), np.moveaxis(d, 0, -1)], axis=-1)
        return projection_operator(phi, w)

    def chunks(self):
        for s in range(0, self.n_elements, self.chunk):
            yield slice(s, min(s + self.chunk, self.n_elements))

    @property
    def pattern(self) -> SparsityPattern:
        """The CSR pattern of the global tangent (built on first use, then cached)."""
        if self._pattern is None:
            self._pattern = SparsityPattern.block(self.edofs, self.edofs,
                                                  (self.n_dofs, self.n_dofs))
        return self._pattern

    def _use_structured_kernel(self) -> bool:
        """The structured kernel, unless asked for the dense one or B is overridden."""
        if self.kernel not in KERNELS:
            raise ValueError(f"kernel must be one of {KERNELS}, got {self.kernel!r}")
        return self.kernel == "structured" and type(self).B is MechanicsAssembler.B

    # ---------------------------------------------------------------- kinematics
    def element_displacements(self, u: np.ndarray) -> np.ndarray:
        """U[e, a, i] from the global vector u (n_dofs,)."""
        u = np.asarray(u, dtype=float)
        if u.shape != (self.n_dofs,):
            raise ValueError(f"u must have shape ({self.n_dofs},), got {u.shape}")
        return u[self.edofs].reshape(self.n_elements, -1, self.dim)

    def deformation_gradient(self, u: np.ndarray, sl: slice = slice(None)) -> np.ndarray:
        """F at the quadrature points of elements ``sl``, (e, q, 3, 3)."""
        U = self.element_displacements(u)[sl]
        H = np.einsum("eai,eqaj->eqij", U, self.G[sl])
        if self.geometry == "3d":
            return deformation_gradient(H)
        u_r = np.einsum("ea,eqa->eq", U[..., 0], self.N[sl])
        return deformation_gradient(H, u_r=u_r, R=self.X[0][sl], hoop_sign=self.hoop_sign)

    def B(self, sl: slice = slice(None)) -> np.ndarray:
        """dF/dU at quadrature points, (e, q, 9, n_local_dofs)."""
        G = self.G[sl]
        e, q, a, d = G.shape
        B = np.zeros((e, q, 3, 3, a, d))
        for i in range(d):
            B[:, :, i, :d, :, i] = np.swapaxes(G, 2, 3)
        if self.geometry == "axisymmetric":
            B[:, :, 2, 2, :, 0] = self.hoop_sign * self.N[sl] / self.X[0][sl][..., None]
        return B.reshape(e, q, 9, a * d)

    def apply_Bt(self, V: np.ndarray, sl: slice = slice(None), *,
                 sum_points: bool = False) -> np.ndarray:
        """sum_x B_p[x, m] V_p[x, ...] without forming B.

        Parameters
        ----------
        V : (e, q, 9, ...) F-space values at the quadrature points of elements ``sl``.
        sum_points : also sum over the quadrature points p.

        Returns
        -------
        (e, q, m, ...), or (e, m, ...) with ``sum_points``; m = a * dim + i.
        """
        G = self.G[sl]                                        # (e, q, a, L)
        e, q, a, d = G.shape
        rest = V.shape[3:]
        V_grad = V.reshape((e, q, 3, 3) + rest)[:, :, :d, :d]  # (e, q, i, L, ...)
        lead, p = ((e,), "") if sum_points else ((e, q), "q")
        out = np.einsum(f"eqaL,eqiL...->e{p}ai...", G, V_grad, optimize=True)
        if self.geometry == "axisymmetric":                   # the hoop row, into i = 0
            hoop = self.hoop_sign * self.N[sl] / self.X[0][sl][..., None]   # (e, q, a)
            out[(slice(None),) * (len(lead) + 1) + (0,)] += np.einsum(
                f"eqa,eq...->e{p}a...", hoop, V[:, :, 8], optimize=True)
        return out.reshape(lead + (a * d,) + rest)

    # ---------------------------------------------------------------- assembly
    def _scatter(self, Re: np.ndarray, sl: slice, out: np.ndarray) -> None:
        """out[edofs] += Re for the elements ``sl`` (duplicates summed)."""
        out += np.bincount(self.edofs[sl].ravel(), weights=Re.ravel(), minlength=self.n_dofs)

    def assemble_vector(self, S_chunks) -> np.ndarray:
        """sum_e sum_p S_p : B_p into a global vector; ``S_chunks`` yields (slice, S)."""
        R = np.zeros(self.n_dofs)
        for sl, S in S_chunks:
            S9 = S.reshape(S.shape[:2] + (9,))
            if self._use_structured_kernel():
                Re = self.apply_Bt(S9, sl, sum_points=True)
            else:
                Re = np.einsum("eqx,eqxm->em", S9, self.B(sl))
            self._scatter(Re, sl, R)
        return R

    def element_matrices(self, sl: slice, T: ElementTangent) -> np.ndarray:
        """K_e (e, m, m) from the F-space tangent of elements ``sl``."""
        if not self._use_structured_kernel():
            return self.element_matrices_dense(sl, T)
        if self.geometry == "3d":
            Ke = self._diag_matrices_3d(sl, T.diag)
        else:
            # (diag_p B_p)^T = B_p^T diag_p^T, then K_e = sum_p B_p^T (diag_p B_p)
            DB_t = self.apply_Bt(np.swapaxes(T.diag, 2, 3), sl)             # (e, q, n, x)
            Ke = self.apply_Bt(np.swapaxes(DB_t, 2, 3), sl, sum_points=True)  # (e, m, n)
        if T.lowrank:
            Ke += self._lowrank_matrices(sl, T.lowrank)
        return Ke

    def _diag_matrices_3d(self, sl: slice, diag: np.ndarray) -> np.ndarray:
        """sum_p B_p^T diag_p B_p in 3D as two batched matrix products (e, m, m).

        With B_p[iJ, (a, j)] = delta_ij G_aJ: T[p, J, i, k, b] = sum_L diag_p[iJ, kL] G_pbL
        per point, then K[(a, i), (b, k)] = sum_(p, J) G_paJ T[p, J, i, k, b] per element
        (one product over points and J together).
        """
        G = self.G[sl]                                                    # (e, q, a, L)
        e, q, a, _ = G.shape
        D = diag.reshape(e, q, 3, 3, 3, 3).transpose(0, 1, 3, 2, 4, 5).reshape(e, q, 27, 3)
        Tm = (D @ np.swapaxes(G, 2, 3)).reshape(e, q * 3, 9 * a)          # ((p, J), (i, k, b))
        GJ = G.transpose(0, 2, 1, 3).reshape(e, a, q * 3)                 # (e, a, (p, J))
        K = (GJ @ Tm).reshape(e, a, 3, 3, a)                              # (e, a, i, k, b)
        return K.transpose(0, 1, 2, 4, 3).reshape(e, 3 * a, 3 * a)

    def _lowrank_matrices(self, sl: slice, lowrank) -> np.ndarray:
        """sum_t (B^T left_t)^T coupling_t (B^T right_t) (e, m, m): B^T of each distinct
        vector once (one :meth:`apply_Bt`), the terms as one product over (t, p)."""
        vectors: list[np.ndarray] = []
        slot: dict[int, int] = {}
        for L, _C, Rv in lowrank:
            for V in (L, Rv):
                if id(V) not in slot:
                    slot[id(V)] = len(vectors)
                    vectors.append(V)
        BV = self.apply_Bt(np.stack(vectors, axis=-1), sl)               # (e, q, m, t)
        BV = np.moveaxis(BV, -1, 0)                                       # (t, e, q, m)
        left = np.stack([BV[slot[id(L)]] for L, _C, _R in lowrank], axis=1)   # (e, t, q, m)
        right = np.stack([BV[slot[id(Rv)]] for _L, _C, Rv in lowrank], axis=1)
        C = np.stack([C for _L, C, _R in lowrank], axis=1)                # (e, t, q, q)
        e, t, q, m = left.shape
        return (np.swapaxes(left.reshape(e, t * q, m), 1, 2)
                @ (C @ right).reshape(e, t * q, m))

    def element_matrices_dense(self, sl: slice, T: ElementTangent) -> np.ndarray:
        """K_e (e, m, m) with the dense B (the original kernel; readable, slower)."""
        B = self.B(sl)
        Ke = np.einsum("eqxm,eqxy,eqyn->emn", B, T.diag, B, optimize=True)
        for L, C, Rv in T.lowrank:
            BL = np.einsum("eqxm,eqx->eqm", B, L)
            BR = np.einsum("eqxn,eqx->eqn", B, Rv)
            Ke += np.einsum("epm,epr,ern->emn", BL, C, BR, optimize=True)
        return Ke

    def assemble_matrix(self, T_chunks) -> sp.csr_matrix:
        """Global sparse tangent from (slice, ElementTangent) chunks."""
        m2 = self.edofs.shape[1] ** 2
        data = np.empty(self.n_elements * m2)
        for sl, T in T_chunks:
            Ke = self.element_matrices(sl, T)
            data[sl.start * m2: sl.stop * m2] = Ke.ravel()
        if self.sparse_assembly == "pattern":
            return self.pattern.assemble(data)
        if self.sparse_assembly == "coo":
            return self._assemble_coo(data)
        raise ValueError(f"sparse_assembly must be one of {SPARSE_ASSEMBLIES}, "
                         f"got {self.sparse_assembly!r}")

    def _assemble_coo(self, data: np.ndarray) -> sp.csr_matrix:
        """The original assembly: COO triplets converted to CSR (sort + sum) every call."""
        if self._coo_index is None:
            m = self.edofs.shape[1]
            self._coo_index = (np.repeat(self.edofs, m, axis=1).ravel(),
                               np.tile(self.edofs, (1, m)).ravel())
        return sp.coo_matrix((data, self._coo_index),
                             shape=(self.n_dofs, self.n_dofs)).tocsr()

    def load_vector(self, b0: np.ndarray) -> np.ndarray:
        """int b0 . v dV for a body force b0 at quadrature points, (e, q, dim) -> (n_dofs,)."""
        fe = np.einsum("eqi,eqa,eq->eai", b0, self.N, self.w).reshape(self.n_elements, -1)
        R = np.zeros(self.n_dofs)
        self._scatter(fe, slice(None), R)
        return R


# -------------------------------------------------------------------- scikit-fem reference

def _virtual_F(v, x, geometry: str, hoop_sign: float = 1.0):
    """dF[v] in scikit-fem layout (3, 3, e, q) from a vector (test or trial) function."""
    g = v.grad
    if geometry == "3d":
        return g
    out = np.zeros((3, 3) + g.shape[2:])
    out[:2, :2] = g
    out[2, 2] = hoop_sign * np.asarray(v)[0] / x[0]   # the DiscreteField is its value
    return out


def reference_residual(mesh, geometry: str, order: int, model, fields_at, u: np.ndarray, *,
                       intorder: int | None = None, fbar: bool = False,
                       body_force=None) -> np.ndarray:
    """The residual int P(F) : dF[v] dV - int b0 . v dV written as a scikit-fem LinearForm.

    ``fields_at(x)`` returns the :class:`QuadratureFields` at points x (dim, e, q);
    ``body_force(x)`` returns (dim, e, q). F-bar (``fbar=True``, Q1 only here) uses the
    element-mean dilatation computed from scikit-fem's own ``dx``.
    """
    intorder = intorder or DEFAULT_INTORDER[order]
    vb = skfem.Basis(mesh, skfem.ElementVector(element_for(mesh, order)), intorder=intorder)
    uh = vb.interpolate(u)
    x = np.asarray(vb.global_coordinates())
    weight = x[0] if geometry == "axisymmetric" else 1.0
    F = _virtual_F(uh, x, geometry)
    F = F + np.eye(3)[:, :, None, None]
    F_b = to_batch(F, 2)
    if fbar:
        if order != 1:
            raise ValueError("reference_residual implements F-bar for Q1 only")
        J = np.linalg.det(F_b)
        dV = vb.dx * weight
        theta = (J * dV).sum(axis=1, keepdims=True) / dV.sum(axis=1, keepdims=True)
        phi = (theta / J) ** (1 / 3)
        Fb = phi[..., None, None] * F_b
        Pb = model.first_piola(Fb, fields_at(x))
        m = np.swapaxes(np.linalg.inv(F_b), -1, -2)
        s = np.einsum("eqij,eqij->eq", Pb, Fb)
        # dFbar[v] = phi (dF - F (m:dF)/3) + F phi/(3 theta) <J m:dF>, <.> the element mean
        P_dev = phi[..., None, None] * Pb - (s / 3.0)[..., None, None] * m
        mean_coeff = ((s * dV).sum(axis=1, keepdims=True) / (3.0 * theta)
                      / dV.sum(axis=1, keepdims=True))
        P_vol = (mean_coeff * J)[..., None, None] * m
        P = from_batch(P_dev + P_vol, 2)
    else:
        P = from_batch(model.first_piola(F_b, fields_at(x)), 2)

    @skfem.LinearForm
    def internal(v, w):
        return np.einsum("ij...,ij...->...", w["P"], _virtual_F(v, w.x, geometry)) * weight

    R = internal.assemble(vb, P=P)
    if body_force is not None:
        @skfem.LinearForm
        def external(v, w):
            return np.einsum("i...,i...->...", body_force(w.x), np.asarray(v)) * weight
        R = R - external.assemble(vb)
    return R


def reference_tangent(mesh, geometry: str, order: int, model, fields_at, u: np.ndarray, *,
                      intorder: int | None = None) -> sp.csr_matrix:
    """The plain tangent int dF[du] : A(F) : dF[v] dV as a scikit-fem BilinearForm."""
    intorder = intorder or DEFAULT_INTORDER[order]
    vb = skfem.Basis(mesh, skfem.ElementVector(element_for(mesh, order)), intorder=intorder)
    uh = vb.interpolate(u)
    x = np.asarray(vb.global_coordinates())
    weight = x[0] if geometry == "axisymmetric" else 1.0
    F = _virtual_F(uh, x, geometry) + np.eye(3)[:, :, None, None]
    A = from_batch(model.tangent(to_batch(F, 2), fields_at(x)), 4)

    @skfem.BilinearForm
    def tangent(du, v, w):
        dF, dv = _virtual_F(du, w.x, geometry), _virtual_F(v, w.x, geometry)
        return np.einsum("ij...,ijkl...,kl...->...", dv, w["A"], dF) * weight

    return tangent.assemble(vb, A=A).tocsr()
