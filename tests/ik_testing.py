"""Helpers for the IK tests: random skeletons, and an FK-only effector for finite differences."""

from __future__ import annotations

import contextlib
import itertools
import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ikviewer.ik import compiled
from ikviewer.kinematics.fk import forward_kinematics, forward_kinematics_batch
from ikviewer.model import Bone, Skeleton

ORDERS = ["".join(p) for p in itertools.permutations("xyz")]
REPO_ROOT = Path(__file__).resolve().parents[1]
DEFAULT_ASF = REPO_ROOT / "assets" / "default.asf"


def random_skeleton(rng: np.random.Generator, n_bones: int = 9, translations: bool = False,
                    asf_like: bool = True, zero_lengths: bool = True) -> Skeleton:
    """A random tree: 6-DOF root, random axis frames, DOF subsets, orders and limits.

    Args:
        rng: the random generator (seeded by the caller).
        n_bones: number of bones, root included.
        translations: give some non-root bones translation DOFs too.
        asf_like: offsets are the parent's tail (ASF); otherwise random offsets (BVH-like).
        zero_lengths: allow a few zero-length bones.
    """
    parents = [-1] + [int(rng.integers(0, i)) for i in range(1, n_bones)]
    specs = []
    for i in range(n_bones):
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        length = 0.0 if (zero_lengths and i > 0 and rng.random() < 0.15) else rng.uniform(0.5, 2)
        if i == 0:
            dofs = ["tx", "ty", "tz", *rng.permutation(["rx", "ry", "rz"])]
        else:
            k = int(rng.integers(0, 4))
            dofs = list(rng.permutation(["rx", "ry", "rz"])[:k])
            if translations and rng.random() < 0.3:
                dofs = [str(rng.choice(["tx", "ty", "tz"]))] + dofs
        specs.append((direction, length, dofs))
    bones = []
    for i, (direction, length, dofs) in enumerate(specs):
        p = parents[i]
        if i == 0:
            offset = rng.normal(size=3)
        elif asf_like:
            offset = specs[p][1] * specs[p][0]
        else:
            offset = rng.normal(size=3)
        bones.append(Bone.create(
            name=f"b{i}", index=i, parent=p,
            children=tuple(j for j in range(n_bones) if parents[j] == i),
            offset=offset, direction=direction, length=length,
            axis_deg=rng.uniform(-180, 180, size=3),
            axis_order=str(rng.choice(["XYZ", "ZYX", "YZX", "XZY"])),
            dofs=tuple(dofs), rotation_order=str(rng.choice(ORDERS)),
        ))
    return Skeleton(name="random", bones=tuple(bones))


def arm_skeleton(lengths: tuple[float, ...] = (2.0, 1.5, 1.0), limits: bool = False) -> Skeleton:
    """A 6-DOF root and a straight chain of 3-DOF bones along +x (for hand-checked cases)."""
    n = len(lengths) + 1
    bones = [Bone.create("root", 0, -1, children=(1,), dofs=("tx", "ty", "tz", "rz", "ry", "rx"))]
    for i, length in enumerate(lengths, start=1):
        prev = lengths[i - 2] if i > 1 else 0.0
        lim = np.radians([[-90, 90], [-90, 90], [-120, 5]]) if limits else None
        bones.append(Bone.create(
            f"j{i}", i, i - 1, children=(i + 1,) if i + 1 < n else (),
            offset=(prev, 0.0, 0.0), direction=(1.0, 0.0, 0.0), length=length,
            dofs=("rx", "ry", "rz"), limits=lim))
    return Skeleton("arm", tuple(bones))


def world_transforms(skeleton: Skeleton, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(rotations (n,3,3), starts (n,3), ends (n,3)) of a pose, by plain FK."""
    fk = forward_kinematics(skeleton, values)
    return fk.rotation_bone_to_world, fk.start_world, fk.end_world


def effector_with_frame_held(chain, values: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Effector of `values` by plain FK; for a through chain, re-rooted so that the start
    bone's world frame is where `reference` puts it (independent of the IK code)."""
    rot, start, end = world_transforms(chain.skeleton, values)
    tip = end[chain.end]
    if not chain.through_ancestor:
        return tip
    rot0, start0, _ = world_transforms(chain.skeleton, reference)
    s = chain.start
    # p_world = T_S0 T_S^{-1} p
    return start0[s] + rot0[s] @ (rot[s].T @ (tip - start[s]))


def fd_jacobian(chain, values: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """(3, n) central finite differences of `effector_with_frame_held` over the chain DOFs."""
    cols = []
    for idx in chain.dof_indices:
        plus, minus = values.copy(), values.copy()
        plus[idx] += h
        minus[idx] -= h
        cols.append((effector_with_frame_held(chain, plus, values)
                     - effector_with_frame_held(chain, minus, values)) / (2 * h))
    return np.array(cols).T


def random_values(rng: np.random.Generator, skeleton: Skeleton, scale: float = 1.0) -> np.ndarray:
    """Random pose values (rotations uniform in +-scale*pi, translations normal)."""
    mask = skeleton.rotation_mask()
    return np.where(mask, rng.uniform(-np.pi, np.pi, skeleton.n_dofs) * scale,
                    rng.normal(size=skeleton.n_dofs))


def arm_starts_and_tips(skeleton: Skeleton, seed: int, count: int = 6
                        ) -> tuple[np.ndarray, np.ndarray]:
    """(count, n_dofs) start poses near rest, the right arm's DOFs random (within 0.3 rad),
    and (count, 3) the right hand's tip in other random arm poses (reachable targets)."""
    rng = np.random.default_rng(seed)
    arm = np.concatenate([np.arange(skeleton.dof_start[b], skeleton.dof_start[b + 1])
                          for b in (skeleton.index(n) for n in ("rhumerus", "rradius"))])
    starts = np.zeros((count, skeleton.n_dofs))
    starts[:, arm] = rng.uniform(-0.3, 0.3, (count, arm.size))
    poses = np.zeros((count, skeleton.n_dofs))
    poses[:, arm] = rng.uniform(-0.8, 0.8, (count, arm.size))
    tips = forward_kinematics_batch(skeleton, poses).end_world[:, skeleton.index("rhand")]
    return starts, tips


@contextlib.contextmanager
def compiled_engine(enable: bool = False) -> Iterator[None]:
    """The compiled kernels loaded inside (``IKVIEWER_COMPILED=1``: the suite runs with 0),
    switched on too with `enable`; after, the switch and the variable as they were."""
    with _switch_kept("1"):
        assert compiled.load(), compiled.status()
        if enable:
            compiled.enable(True)
        yield


@contextlib.contextmanager
def numpy_engine() -> Iterator[None]:
    """The numpy engine inside, whatever the run's mode (``IKVIEWER_TEST_COMPILED=1`` runs
    the suite with the compiled path on): the switch off and ``IKVIEWER_COMPILED=0``; after,
    the switch and the variable as they were. For tests of numpy's own behaviour."""
    with _switch_kept("0"):
        compiled.enable(False)
        yield


@contextlib.contextmanager
def _switch_kept(variable: str) -> Iterator[None]:
    """``IKVIEWER_COMPILED`` set to `variable` inside; after, it and the compiled switch as
    they were."""
    before = os.environ.get("IKVIEWER_COMPILED")
    was_on = compiled.is_enabled()
    os.environ["IKVIEWER_COMPILED"] = variable
    try:
        yield
    finally:
        compiled.enable(was_on)
        if before is None:
            del os.environ["IKVIEWER_COMPILED"]
        else:
            os.environ["IKVIEWER_COMPILED"] = before


def suite_engine() -> str:
    """The engine the run's mode gives the default (auto) path: "compiled" under
    ``IKVIEWER_TEST_COMPILED=1`` (tests/conftest.py), else "numpy" (``IKVIEWER_COMPILED=0``)."""
    return "compiled" if os.environ.get("IKVIEWER_TEST_COMPILED") == "1" else "numpy"


def from_python(kernel):
    """A compiled caller of numba kernel `kernel` that Python can call: kernels only other
    kernels call are compiled without a CPython wrapper (`units.INNER`), so a test calls
    them through this (compiled once per test session, not cached)."""
    from numba import njit  # noqa: PLC0415 (the compiled tests only)

    @njit
    def call(*arguments):
        return kernel(*arguments)

    return call
