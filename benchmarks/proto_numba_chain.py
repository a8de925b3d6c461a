"""Prototype, not used by ikviewer: what compiled kernels would buy the IK (one printed table).

Run from the repository root (needs ``pip install numba``; without it the script says so)::

    python benchmarks/proto_numba_chain.py

Issue 7's chain targets (at or below Pinocchio's 0.14-0.34 ms cold solve, Blender's 0.05 ms)
are out of reach of the numpy engine (about 200 small array operations per iteration). This
script measures the other road. It compiles, with numba, one dls iteration of an ancestor
chain exactly as the goals core does it without limits (the reduced model's FK from the same
tables, the axes, the position Jacobian, the damped 3x3 solve by cofactors, the 45 degree cap
and the monotone acceptance with trust), runs it on the built-in skeleton's thorax -> rhand
chain (12 DOFs) towards 200 seeded reachable targets from the rest pose, and prints:

* what importing numba and compiling the kernel costs on first use, and importing numba and
  loading the cached kernel in a fresh process (the kernel's source and numba's cache live in
  ``~/.cache/ikviewer/proto_numba``);
* iterations and microseconds per iteration and per solve, compiled and with ikviewer's own
  ``solve`` (``use_limits=False``, the same chain problems, built beforehand);
* how far the two end poses are apart (they run the same arithmetic in other orders).
"""

from __future__ import annotations

import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[1]
if str(REPO_ROOT) not in sys.path:  # run as a script from a checkout, no install needed
    sys.path.insert(0, str(REPO_ROOT))

from ikviewer.formats.asf import read_asf  # noqa: E402
from ikviewer.ik import GoalParams, build_chain, chain_problem, solve  # noqa: E402
from ikviewer.kinematics.fk import forward_kinematics  # noqa: E402

KERNEL_DIR = Path.home() / ".cache" / "ikviewer" / "proto_numba"

try:
    import numba
except ImportError:  # pragma: no cover
    numba = None


def _kernel_source() -> str:
    return '''
import math
import numpy as np
from numba import njit


@njit(cache=True)
def fk(x, sin_index, sin_mask, sin_bias, basis, trans_bone, trans_axes, trans_values,
       parents, tail, world, tips):
    nb = basis.shape[0] - 1
    for b in range(nb):
        u = np.empty((3, 3))
        for s in range(3):
            for c in range(3):
                u[s, c] = math.sin(x[sin_index[b, s, c]] * sin_mask[b, s, c] + sin_bias[b, s, c])
        local = np.zeros(16)
        for p in range(3):
            for q in range(3):
                pq = u[0, p] * u[1, q]
                for r in range(3):
                    t = pq * u[2, r]
                    row = basis[b, 9 * p + 3 * q + r]
                    for k in range(16):
                        local[k] += t * row[k]
        for k in range(trans_bone.shape[0]):
            if trans_bone[k] == b:
                local[4 * trans_axes[k] + 3] += x[trans_values[k]]
        if parents[b] < 0:
            for k in range(16):
                world[b, k // 4, k % 4] = local[k]
        else:
            pw = world[parents[b]]
            for i in range(4):
                for j in range(4):
                    acc = 0.0
                    for k in range(4):
                        acc += pw[i, k] * local[4 * k + j]
                    world[b, i, j] = acc
        for i in range(3):
            tips[b, i] = (world[b, i, 0] * tail[b, 0] + world[b, i, 1] * tail[b, 1]
                          + world[b, i, 2] * tail[b, 2] + world[b, i, 3])


@njit(cache=True)
def solve_chain(x, moving, end, target, sin_index, sin_mask, sin_bias, basis, trans_bone,
                trans_axes, trans_values, parents, tail, axis_frame, axis_angle, coefficients,
                dof_bone, damping, cap, epsilon, max_iterations):
    nb = basis.shape[0] - 1
    n = moving.shape[0]
    world = np.zeros((nb, 4, 4))
    tips = np.zeros((nb, 3))
    fk(x, sin_index, sin_mask, sin_bias, basis, trans_bone, trans_axes, trans_values,
       parents, tail, world, tips)
    err = target - tips[end]
    total = math.sqrt(err[0] ** 2 + err[1] ** 2 + err[2] ** 2)
    trust = 1.0
    candidate = x.copy()
    jac = np.zeros((3, n))
    for it in range(max_iterations):
        if total <= epsilon:
            return it, total
        for j in range(n):
            a = x[axis_angle[j]]
            u0, u1, u2 = 1.0, math.cos(a), math.sin(a)
            carrier = world[axis_frame[j]]
            local = np.empty(3)
            for k in range(3):
                local[k] = (u0 * coefficients[j, 0, k] + u1 * coefficients[j, 1, k]
                            + u2 * coefficients[j, 2, k])
            w = np.empty(3)
            for i in range(3):
                w[i] = (carrier[i, 0] * local[0] + carrier[i, 1] * local[1]
                        + carrier[i, 2] * local[2])
            pivot = world[dof_bone[j]]
            lx = tips[end, 0] - pivot[0, 3]
            ly = tips[end, 1] - pivot[1, 3]
            lz = tips[end, 2] - pivot[2, 3]
            jac[0, j] = w[1] * lz - w[2] * ly
            jac[1, j] = w[2] * lx - w[0] * lz
            jac[2, j] = w[0] * ly - w[1] * lx
        lam = min(damping, total)
        nm = np.zeros((3, 3))
        for i in range(3):
            for k in range(3):
                acc = 0.0
                for j in range(n):
                    acc += jac[i, j] * jac[k, j]
                nm[i, k] = acc
        a_, b_, c_ = nm[0, 0] + lam * lam, nm[0, 1], nm[0, 2]
        d_, e_, f_ = nm[1, 1] + lam * lam, nm[1, 2], nm[2, 2] + lam * lam
        c00, c01, c02 = d_ * f_ - e_ * e_, c_ * e_ - b_ * f_, b_ * e_ - c_ * d_
        c11, c12, c22 = a_ * f_ - c_ * c_, b_ * c_ - a_ * e_, a_ * d_ - b_ * b_
        det = a_ * c00 + b_ * c01 + c_ * c02
        w0 = (c00 * err[0] + c01 * err[1] + c02 * err[2]) / det
        w1 = (c01 * err[0] + c11 * err[1] + c12 * err[2]) / det
        w2 = (c02 * err[0] + c12 * err[1] + c22 * err[2]) / det
        largest = 0.0
        delta = np.empty(n)
        for j in range(n):
            delta[j] = w0 * jac[0, j] + w1 * jac[1, j] + w2 * jac[2, j]
            largest = max(largest, abs(delta[j]))
        scale = cap / largest if largest > cap else 1.0
        for k in range(x.shape[0]):
            candidate[k] = x[k]
        for j in range(n):
            candidate[moving[j]] = x[moving[j]] + trust * scale * delta[j]
        new_world = np.zeros((nb, 4, 4))
        new_tips = np.zeros((nb, 3))
        fk(candidate, sin_index, sin_mask, sin_bias, basis, trans_bone, trans_axes,
           trans_values, parents, tail, new_world, new_tips)
        new_err = target - new_tips[end]
        new_total = math.sqrt(new_err[0] ** 2 + new_err[1] ** 2 + new_err[2] ** 2)
        if new_total <= total * (1.0 + 1e-12):
            x[:] = candidate
            world, tips, err, total = new_world, new_tips, new_err, new_total
            trust = min(1.0, 2.0 * trust)
        else:
            trust *= 0.5
    return max_iterations, total
'''


def _tables(problem):
    """The reduced model's tables, as the kernel reads them."""
    model = problem.model
    plan = model.plan
    nb = model.sub.n_bones
    parents = np.array([b.parent for b in model.sub.bones], dtype=np.int64)
    translations = plan._translations
    trans_bone = np.array([b for b, axes, _ in translations for _ in axes], dtype=np.int64)
    trans_axes = np.array([a for _, axes, _ in translations for a in axes], dtype=np.int64)
    trans_values = np.array([v for _, _, values in translations for v in values], dtype=np.int64)
    end = model.reduced_index[int(problem.goal_bones[0])]
    return (model.moving.astype(np.int64), end, plan._sin_value_index.astype(np.int64),
            plan._sin_mask, plan._sin_bias, plan.local_basis, trans_bone, trans_axes,
            trans_values, parents, plan._tail_homogeneous[:nb, :, 0].copy(),
            model._axis_frame.astype(np.int64), model._axis_angle.astype(np.int64),
            model._coefficients, model.dof_bone.astype(np.int64))


def _start_up_cost() -> str:
    """Import + first call of the kernel in a fresh process (compiles once, then cached)."""
    code = ("import time, sys; t = time.perf_counter(); sys.path.insert(0, 'benchmarks');"
            "import proto_numba_chain as p; p.main(['--first-call'])")
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO_ROOT, capture_output=True,
                         text=True, check=True)
    return out.stdout.strip()


def main(argv: list[str] | None = None) -> int:
    """Print the table; returns 0."""
    argv = sys.argv[1:] if argv is None else argv
    if numba is None:
        print("numba is not installed (pip install numba): nothing to measure")
        return 0
    began = time.perf_counter()
    KERNEL_DIR.mkdir(parents=True, exist_ok=True)
    source = KERNEL_DIR / "ikviewer_proto_kernel.py"
    if not source.is_file() or source.read_text() != _kernel_source():
        source.write_text(_kernel_source())  # (numba caches the compiled kernel beside it)
    if str(KERNEL_DIR) not in sys.path:
        sys.path.insert(0, str(KERNEL_DIR))
    from ikviewer_proto_kernel import solve_chain  # noqa: PLC0415

    skeleton = read_asf(REPO_ROOT / "assets" / "default.asf")
    chain = build_chain(skeleton, "thorax", "rhand")
    rest = np.zeros(skeleton.n_dofs)
    problem = chain_problem(chain, np.zeros(3), use_limits=False)
    tables = _tables(problem)
    moving, end, rest_tables = tables[0], tables[1], tables[2:]
    params = GoalParams(use_limits=False)
    damping = params.damping * problem.length_scale
    cap = math.radians(params.max_angle_step_deg)
    x_rest = problem.model.sub_values(rest[None])[0]
    first = np.array(forward_kinematics(skeleton, rest).end_world[chain.end])
    solve_chain(x_rest.copy(), moving, end, first + 1.0, *rest_tables, damping, cap,
                params.epsilon, 500)
    compiled = time.perf_counter() - began
    if "--first-call" in argv:
        print(f"import + first call {time.perf_counter() - began:.2f} s")
        return 0
    rng = np.random.default_rng(2024)
    limits = np.clip(skeleton.limits(), -np.pi, np.pi)
    targets = []
    for _ in range(200):
        pose = rest.copy()
        dofs = chain.dof_indices
        pose[dofs] = rng.uniform(limits[dofs, 0], limits[dofs, 1])
        targets.append(forward_kinematics(skeleton, pose).end_world[chain.end])
    rows = {}
    problems = [chain_problem(chain, target, use_limits=False) for target in targets]
    for label in ("numba kernel", "ikviewer solve"):
        best, iterations, finals = math.inf, [], []
        for _ in range(3):
            iterations, finals = [], []
            t0 = time.perf_counter()
            for target, one in zip(targets, problems, strict=True):
                if label == "numba kernel":
                    x = x_rest.copy()
                    its, _ = solve_chain(x, moving, end, np.asarray(target), *rest_tables,
                                         damping, cap, params.epsilon, 500)
                    finals.append(x[moving])
                else:
                    result = solve(one, rest, params)
                    its = result.iterations
                    finals.append(result.values[chain.dof_indices])
                iterations.append(its)
            best = min(best, time.perf_counter() - t0)
        rows[label] = (best / len(targets), np.array(iterations), finals)
    print(f"numba {numba.__version__}; compile (first use) + import {compiled:.2f} s; "
          f"{_start_up_cost()} (fresh process, cached kernel)")
    print("| way | median iterations | us / iteration | ms / solve |")
    print("|---|---|---|---|")
    for label, (seconds, its, _) in rows.items():
        print(f"| {label} | {np.median(its):.0f} | {seconds / its.mean() * 1e6:.1f} | "
              f"{seconds * 1e3:.3f} |")
    # the numba kernel's x is in reduced order; compare the chain's DOF values as angles
    ours = np.array([f for f in rows["ikviewer solve"][2]])
    moving_full = problem.model.value_index[moving]
    order = [list(moving_full).index(v) for v in chain.dof_indices]
    theirs = np.array([f[order] for f in rows["numba kernel"][2]])
    print(f"end poses apart by at most {np.abs(ours - theirs).max():.2e} rad "
          f"(median {np.median(np.abs(ours - theirs).max(axis=1)):.2e})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
