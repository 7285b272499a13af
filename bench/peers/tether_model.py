"""The lumped-mass tether of a tros spec, written the way a researcher would
write it for SciPy: one vectorised NumPy right-hand side.

Read from the spec file itself (tomllib) with tros's conventions
(model-spec/README.md, "Expansion into a System"):

* the tether of n elements is split into n equal elements of rest length
  l = rest_length / n; interior nodes ``<tether>[k]`` start on the straight
  line between the tether's ends (``initial.state = "as-given"``), with
  linearly interpolated velocities;
* lumped masses: each element carries m_e = mass_per_length * rest_length / n,
  half to each end point, so an interior node gets m_e and a tether end gets
  m_e / 2 plus its node's own ``mass`` (falling-5kg: 0.225 kg and
  5 + 0.1125 = 5.1125 kg);
* tension N = EF (L - l) / l (``bilateral``) or EF max(L - l, 0) / l
  (``tension-only``), elastic energy N^2 l / (2 EF);
* generalized coordinates: a free point has ``dimensions`` coordinates (its
  position), a ``{ line = d }`` point one, s, with x = x0 + s d (d
  normalised), a fixed node or an anchor none; the mass matrix is diagonal;
* energy = kinetic + elastic + gravity (-m g.x) + external (-P.x), conserved;
* ``initial.state = "static"``: the static equilibrium with the held nodes
  (and anchors) kept -- the potential minimised by a trust-region Newton
  method with the exact Hessian from a parabolic sag guess, then polished by
  Newton steps -- then released at rest.

Supported: what the bundled examples use -- one tether, whose two ends are
anchors or nodes, uniform gravity, constant forces, free / fixed / line
constraints.  Anything else raises NotImplementedError.

The state is laid out along the chain (from the tether's ``from`` end to its
``to`` end), not in tros's dof order; positions are compared by point name.
"""
import csv
import tomllib

import numpy as np


class TetherModel:
    def __init__(self, spec_path):
        with open(spec_path, "rb") as f:
            spec = tomllib.load(f)
        self.spec = spec
        self.name = spec["model"]["name"]
        dim = self.dim = int(spec["model"]["dimensions"])
        grav = spec.get("gravity", {})
        if "central" in grav:
            raise NotImplementedError("central gravity")
        g = self.g = np.array(grav.get("uniform", [0.0] * dim), float)
        tethers = spec.get("tether", [])
        if len(tethers) != 1:
            raise NotImplementedError("exactly one tether")
        t = tethers[0]
        ends = {}
        for a in spec.get("anchor", []):
            ends[a["name"]] = dict(pos=a["position"], vel=[0.0] * dim, mass=0.0, kind=("fixed",))
        for nd in spec.get("node", []):
            c = nd.get("constraint", "free")
            if c == "free":
                kind = ("free",)
            elif c == "fixed":
                kind = ("fixed",)
            elif isinstance(c, dict) and "line" in c:
                d = np.array(c["line"], float)
                kind = ("line", d / np.linalg.norm(d))
            else:
                raise NotImplementedError(f"constraint {c!r}")
            ends[nd["name"]] = dict(pos=nd["position"], vel=nd.get("velocity", [0.0] * dim),
                                    mass=float(nd.get("mass", 0.0)), kind=kind)
        if set(ends) != {t["from"], t["to"]}:
            raise NotImplementedError("points that are not ends of the tether")
        self.named_nodes = [nd["name"] for nd in spec.get("node", [])]

        n = self.n_el = int(t["elements"])
        L0 = float(t["rest_length"])
        ea = float(t["axial_stiffness"]) if "axial_stiffness" in t else float(t["young_modulus"]) * float(t["area"])
        mpl = float(t["mass_per_length"]) if "mass_per_length" in t else float(t["density"]) * float(t["area"])
        law = t.get("law", "bilateral")
        if law not in ("bilateral", "tension-only"):
            raise NotImplementedError(law)
        self.tension_only = law == "tension-only"
        A, Bn = ends[t["from"]], ends[t["to"]]
        pa, pb = np.array(A["pos"], float), np.array(Bn["pos"], float)
        va, vb = np.array(A["vel"], float), np.array(Bn["vel"], float)
        me = mpl * L0 / n
        s = np.arange(n + 1)[:, None] / n
        X0 = pa + s * (pb - pa)                  # chain points, from -> to
        V0 = va + s * (vb - va)
        self.names = [t["from"]] + [f"{t['name']}[{k}]" for k in range(1, n)] + [t["to"]]
        self.index = {nm: i for i, nm in enumerate(self.names)}
        kinds = [A["kind"]] + [("free",)] * (n - 1) + [Bn["kind"]]
        mass = np.full(n + 1, me)
        mass[0] = A["mass"] + me / 2.0
        mass[n] = Bn["mass"] + me / 2.0
        self.mass = mass
        self.npts = n + 1
        self.l = L0 / n
        self.ea = ea
        self.k = ea / self.l                     # EF / l

        # generalized coordinates: X = origin + B q
        cols = []
        for i, kd in enumerate(kinds):
            if kd[0] == "free":
                for c in range(dim):
                    e = np.zeros(dim); e[c] = 1.0
                    cols.append((i, e, True))
            elif kd[0] == "line":
                cols.append((i, kd[1], False))
        self.ndof = nd_ = len(cols)
        B = np.zeros((self.npts * dim, nd_))
        origin = X0.copy()
        q0 = np.zeros(nd_); v0 = np.zeros(nd_)
        for j, (i, e, free) in enumerate(cols):
            B[i * dim:(i + 1) * dim, j] = e
            if free:
                origin[i] = 0.0
                q0[j] = X0[i] @ e
            v0[j] = V0[i] @ e
        self.B, self.origin = B, origin.ravel()
        self.Mgen = np.array([mass[i] for i, _, _ in cols])
        self.dof_point = np.array([i for i, _, _ in cols])
        movable = sorted({i for i, _, _ in cols})
        # fast path: only free points, contiguous along the chain
        self.fast = (all(kinds[i][0] == "free" for i in movable)
                     and movable == list(range(movable[0], movable[-1] + 1)))
        self.lo, self.hi = movable[0], movable[-1] + 1

        P = np.zeros((self.npts, dim))
        for f in spec.get("force", []):
            P[self.index[f["node"]]] += np.array(f["value"], float)
        self.P = P
        self.Fconst = mass[:, None] * g[None, :] + P   # gravity + [[force]]

        self.t_end = float(spec["solver"]["t_end"])
        self.interval = float(spec.get("output", {}).get("interval", self.t_end / 100))
        init = spec.get("initial", {})
        self.static_iterations = self.static_residual = None
        if init.get("state", "as-given") == "static":
            held = {self.index[h] for h in init.get("held", [])}
            q0 = self.statics(q0, held)
            v0 = np.zeros(nd_)
        self.q0, self.v0 = q0, v0
        self.y0 = np.concatenate([q0, v0])

    # ------------------------------------------------------------------
    def positions(self, q):
        return (self.origin + self.B @ q).reshape(self.npts, self.dim)

    def tensions(self, X):
        d = X[1:] - X[:-1]
        L = np.sqrt(np.einsum("ij,ij->i", d, d))
        N = self.k * (L - self.l)
        if self.tension_only:
            N = np.maximum(N, 0.0)
        return d, L, N

    def forces(self, X):
        d, L, N = self.tensions(X)
        f = d * (N / L)[:, None]
        F = self.Fconst.copy()
        F[:-1] += f
        F[1:] -= f
        return F

    def make_rhs(self):
        """y' = (v, M^-1 Q(q)), vectorised; returns (rhs, counter)."""
        n, dim, npts = self.ndof, self.dim, self.npts
        k, l, Fconst = self.k, self.l, self.Fconst
        tension_only = self.tension_only
        counter = [0]
        if self.fast:
            lo, hi = self.lo, self.hi
            X = self.positions(self.q0).copy()          # fixed ends stay put
            Minv = (1.0 / self.mass[lo:hi])[:, None]

            def rhs(t, y):
                counter[0] += 1
                X[lo:hi] = y[:n].reshape(-1, dim)
                d = X[1:] - X[:-1]
                L = np.hypot(d[:, 0], d[:, 1]) if dim == 2 else np.sqrt(np.einsum("ij,ij->i", d, d))
                N = k * (L - l)
                if tension_only:
                    np.maximum(N, 0.0, out=N)
                f = d * (N / L)[:, None]
                F = Fconst.copy()
                F[:-1] += f
                F[1:] -= f
                return np.concatenate((y[n:], (F[lo:hi] * Minv).ravel()))
        else:
            B, BT, origin = self.B, self.B.T.copy(), self.origin
            Minv = 1.0 / self.Mgen

            def rhs(t, y):
                counter[0] += 1
                X = (origin + B @ y[:n]).reshape(npts, dim)
                d = X[1:] - X[:-1]
                L = np.hypot(d[:, 0], d[:, 1]) if dim == 2 else np.sqrt(np.einsum("ij,ij->i", d, d))
                N = k * (L - l)
                if tension_only:
                    np.maximum(N, 0.0, out=N)
                f = d * (N / L)[:, None]
                F = Fconst.copy()
                F[:-1] += f
                F[1:] -= f
                return np.concatenate((y[n:], (BT @ F.ravel()) * Minv))
        return rhs, counter

    def energy(self, y):
        """(kinetic, elastic, gravity, external, total) of a state."""
        q, v = y[:self.ndof], y[self.ndof:]
        X = self.positions(q)
        kin = 0.5 * float(np.sum(self.Mgen * v * v))
        _, _, N = self.tensions(X)
        ela = float(np.sum(N * N) * self.l / (2.0 * self.ea))
        grav = float(-np.sum(self.mass[:, None] * self.g[None, :] * X))
        ext = float(-np.sum(self.P * X))
        return kin, ela, grav, ext, kin + ela + grav + ext

    # ------------------------------------------------------------------
    def statics(self, q, held):
        """Static equilibrium, `held` points (and anchors) kept: trust-region
        Newton on the potential, then Newton on the forces, from a parabola
        hanging below the chord with the rest length as its arc length."""
        n = self.n_el
        q = q.copy()
        X = self.positions(q)
        pa, pb = X[0], X[-1]
        L0 = self.l * n
        if L0 > np.linalg.norm(pb - pa) and np.any(self.g):
            gdir = self.g / np.linalg.norm(self.g)
            s = np.linspace(0.0, 1.0, n + 1)[:, None]

            def shape(h):
                return pa + s * (pb - pa) + 4 * h * s * (1 - s) * gdir

            lo, hi = 0.0, L0
            for _ in range(200):
                mid = 0.5 * (lo + hi)
                arc = np.sum(np.linalg.norm(np.diff(shape(mid), axis=0), axis=1))
                lo, hi = (mid, hi) if arc < L0 else (lo, mid)
            guess = shape(0.5 * (lo + hi))
            for j in range(self.ndof):
                i = self.dof_point[j]
                if i not in held and 0 < i < n:
                    q[j] = guess[i][j - self.dof_of(i)]
        idx = np.array([j for j in range(self.ndof) if self.dof_point[j] not in held])
        mov = np.array(sorted({int(self.dof_point[j]) for j in idx}))

        def full(x):
            qq = q.copy(); qq[idx] = x
            return qq

        def potential(x):  # of the movable points only (the held ones' is constant)
            X = self.positions(full(x))
            _, _, N = self.tensions(X)
            return float(np.sum(N * N) * self.l / (2.0 * self.ea) - np.sum(self.Fconst[mov] * X[mov]))

        def resid(x):
            return (self.B.T @ self.forces(self.positions(full(x))).ravel())[idx]

        def hess(x):
            return self.stiffness(full(x))[np.ix_(idx, idx)]

        # A nearly inextensible cable defeats plain Newton from a rough guess:
        # minimise the potential by a trust-region Newton method, then polish.
        from scipy.optimize import minimize
        res = minimize(potential, q[idx], jac=lambda x: -resid(x), hess=hess,
                       method="trust-exact", options=dict(gtol=1e-10, maxiter=1000))
        x, best = res.x, np.max(np.abs(resid(res.x)))
        for it in range(5):
            xt = x + np.linalg.solve(hess(x), resid(x))
            rt = np.max(np.abs(resid(xt)))
            if rt >= best:
                break
            x, best = xt, rt
        self.static_iterations = res.nit
        self.static_residual = float(best)
        return full(x)

    def dof_of(self, i):
        return int(np.flatnonzero(self.dof_point == i)[0])

    def stiffness(self, q):
        """K = -dQ/dq in generalized coordinates."""
        dim = self.dim
        X = self.positions(q)
        d, L, N = self.tensions(X)
        Kp = np.zeros((self.npts * dim, self.npts * dim))
        for e in range(self.n_el):
            u = d[e] / L[e]
            kk = 0.0 if (self.tension_only and N[e] <= 0) else self.k
            Ke = (N[e] / L[e]) * np.eye(dim) + (kk - N[e] / L[e]) * np.outer(u, u)
            sa, sb = slice(e * dim, e * dim + dim), slice((e + 1) * dim, (e + 2) * dim)
            Kp[sa, sa] += Ke; Kp[sb, sb] += Ke; Kp[sa, sb] -= Ke; Kp[sb, sa] -= Ke
        return self.B.T @ Kp @ self.B


def read_tros_nodes(path, names=None):
    """tros nodes.csv -> {name: (t (T,), positions (T, 3))}."""
    data = {}
    with open(path) as f:
        r = csv.reader(f)
        next(r)
        for row in r:
            if names is not None and row[1] not in names:
                continue
            data.setdefault(row[1], []).append([float(row[0]), float(row[2]), float(row[3]), float(row[4])])
    return {nm: (np.array(v)[:, 0], np.array(v)[:, 1:]) for nm, v in data.items()}


def read_tros_energy(path):
    """tros energy.csv -> (t, total)."""
    a = np.loadtxt(path, delimiter=",", skiprows=1)
    return a[:, 0], a[:, 5]
