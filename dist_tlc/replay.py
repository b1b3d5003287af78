"""Prioritized experience replay (Schaul et al. 2016, as used by Ape-X) with frame de-duplication.

Memory layout (why: a 4-frame stack per obs and per next_obs would cost 8 frames per transition;
here each frame is stored once, so a transition costs about one frame plus ~130 bytes):
  * frame ring   `frame_capacity` = ceil(frames_per_transition * capacity) frames, in arrival
                 order; global frame index g (int64, never reused) lives in slot g % frame_capacity.
  * actor tables per actor, its last `ref_window` frame serials -> g, to resolve references.
  * transition ring `capacity` slots: the g of its 2*stack frames (obs stack, next_obs stack),
                 action, n-step return, discount, done, and a global transition id.
  * sum tree     sampling priorities p = (|td| + eps) ** alpha, one leaf per transition slot.
Eviction rule: the transition ring is FIFO (the oldest transition is overwritten at capacity), and
a transition is dropped (priority 0, invalid) as soon as the oldest frame it references is
overwritten in the frame ring, so a stack is never rebuilt from a foreign frame.

Threads: add, sample and update_priorities may run in different threads (the Ape-X learner's
replay sampler samples while the learner thread adds and writes priorities). One lock guards the
tables; sample copies the frames of its stacks outside it and then checks, under the lock, that no
add overwrote one of them meanwhile (if one did, it draws again with the lock held).
"""
from __future__ import annotations

import json
import math
import threading

import numpy as np

__all__ = ["SumTree", "PrioritizedReplay"]


def _check_priorities(pri: np.ndarray) -> None:
    """A sum tree's priorities (non-empty float64) must be finite and >= 0."""
    if not np.all(np.isfinite(pri)) or pri.min() < 0:
        raise ValueError("priorities must be finite and >= 0")


MADV_POPULATE_WRITE = 23  # Linux 5.14+: fault pages in for writing, keeping their contents


def populate(array: np.ndarray) -> bool:
    """Fault in every whole page of `array` for writing (madvise MADV_POPULATE_WRITE): its contents
    stay, its memory becomes resident, and a later first write no longer waits for the kernel to
    zero a fresh page. Releases the GIL while the kernel works. False where the platform or kernel
    does not have it (the array is then untouched)."""
    import ctypes
    import mmap
    import sys
    if not sys.platform.startswith("linux") or array.nbytes == 0:
        return False
    page = mmap.PAGESIZE
    start, end = array.ctypes.data, array.ctypes.data + array.nbytes
    lo = -(-start // page) * page  # the first whole page (the bytes before it: a partial page)
    length = (end - lo) // page * page
    if length <= 0:
        return True
    libc = ctypes.CDLL(None, use_errno=True)
    libc.madvise.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]
    return libc.madvise(lo, length, MADV_POPULATE_WRITE) == 0


class SumTree:
    """Array-based binary sum tree over `capacity` non-negative priorities.

    Leaves are padded to a power of two (padding leaves hold 0, so they are never found)."""

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.capacity = int(capacity)
        self._size = 1 << max(0, (self.capacity - 1).bit_length())  # leaves, power of two
        self._depth = self._size.bit_length() - 1
        self._tree = np.zeros(2 * self._size, dtype=np.float64)  # node 1 is the root

    @property
    def total(self) -> float:
        """Sum of all priorities."""
        return float(self._tree[1])

    @property
    def nbytes(self) -> int:
        return int(self._tree.nbytes)

    def priorities(self, indices: np.ndarray | None = None) -> np.ndarray:
        """Leaf priorities (a copy), all of them or at `indices`."""
        leaves = self._tree[self._size : self._size + self.capacity]
        return leaves.copy() if indices is None else leaves[np.asarray(indices, dtype=np.int64)]

    def update(self, indices: np.ndarray, priorities: np.ndarray) -> None:
        """Set leaf priorities and recompute their ancestors from their children (no drift)."""
        idx = np.asarray(indices, dtype=np.int64).ravel()
        pri = np.asarray(priorities, dtype=np.float64).ravel()
        if idx.shape != pri.shape:
            raise ValueError(f"indices shape {idx.shape} != priorities shape {pri.shape}")
        if idx.size == 0:
            return
        if idx.min() < 0 or idx.max() >= self.capacity:
            raise ValueError(f"indices must be in [0, {self.capacity}), got range [{idx.min()}, {idx.max()}]")
        _check_priorities(pri)
        tree = self._tree
        node = idx + self._size
        tree[node] = pri
        # Every ancestor, level by level, recomputed from its two children. A parent shared by
        # several leaves appears several times and gets the same sum each time, so no np.unique.
        left = np.empty_like(node)
        for _ in range(self._depth):
            np.right_shift(node, 1, out=node)
            np.left_shift(node, 1, out=left)
            tree[node] = tree[left] + tree[left + 1]

    def update_range(self, start: int, priorities: np.ndarray) -> None:
        """`update` of the leaves start, start + 1, ... (mod capacity): what a FIFO ring writes.
        The same tree as `update` of those indices, level by level over slices (no index arrays)."""
        pri = np.asarray(priorities, dtype=np.float64).ravel()
        n = pri.size
        if n == 0:
            return
        if n > self.capacity:
            raise ValueError(f"{n} priorities for a tree of capacity {self.capacity}")
        _check_priorities(pri)
        start = int(start) % self.capacity
        first = min(n, self.capacity - start)  # the run up to the end of the leaves, then the wrapped rest
        self._update_run(start, pri[:first])
        if first < n:
            self._update_run(0, pri[first:])

    SCALAR_NODES = 4  # a level with this few changed nodes is summed node by node (a numpy call costs more)

    def _update_run(self, start: int, pri: np.ndarray) -> None:
        tree = self._tree
        lo = start + self._size
        hi = lo + pri.size  # nodes [lo, hi) of the current level changed
        tree[lo:hi] = pri
        for _ in range(self._depth):
            lo, hi = lo >> 1, ((hi - 1) >> 1) + 1
            if hi - lo <= self.SCALAR_NODES:  # near the root: the same sums, as Python floats
                break
            np.add(tree[2 * lo : 2 * hi : 2], tree[2 * lo + 1 : 2 * hi + 1 : 2], out=tree[lo:hi])
        else:
            return
        while lo >= 1:  # the last few nodes of each level up to the root (float64 adds, as np.add's)
            for node in range(lo, hi):
                tree[node] = tree.item(2 * node) + tree.item(2 * node + 1)
            lo, hi = lo >> 1, ((hi - 1) >> 1) + 1

    def find_prefix(self, values: np.ndarray) -> np.ndarray:
        """For each v in [0, total), the leaf i with cumsum[i-1] <= v < cumsum[i] (vectorized)."""
        v = np.array(values, dtype=np.float64, copy=True).ravel()
        node = np.ones(v.shape, dtype=np.int64)
        for _ in range(self._depth):
            left = 2 * node
            lsum = self._tree[left]
            right = v >= lsum
            v = np.where(right, v - lsum, v)
            node = np.where(right, left + 1, left)
        leaf = node - self._size
        bad = self._tree[node] <= 0  # float rounding at a segment edge can land on a 0 leaf
        if bad.any():
            pos = np.flatnonzero(self._tree[self._size : self._size + self.capacity] > 0)
            if pos.size == 0:
                raise ValueError("find_prefix on a sum tree whose total is 0")
            j = np.clip(np.searchsorted(pos, leaf[bad], side="right") - 1, 0, pos.size - 1)
            leaf[bad] = pos[j]
        return leaf

    def sample(self, batch: int, rng: np.random.Generator) -> np.ndarray:
        """Stratified proportional sampling: one uniform draw in each of `batch` equal segments
        of the total priority mass."""
        if batch < 1:
            raise ValueError(f"batch must be >= 1, got {batch}")
        total = self.total
        if total <= 0:
            raise ValueError("cannot sample: total priority is 0")
        values = (np.arange(batch) + rng.random(batch)) * (total / batch)
        return self.find_prefix(np.minimum(values, np.nextafter(total, 0.0)))


def _checked_batch(frame_shape: tuple[int, ...], frame_dtype: np.dtype, stack: int, frame_serials, frames,
                   obs_refs, next_obs_refs, actions, returns, discounts, dones, priorities, agents) -> tuple:
    """add()'s arguments as arrays of the replay's shapes and dtypes: (serials, frames, obs_refs,
    next_obs_refs, columns by name); a wrong shape, dtype or a non-finite priority is a ValueError."""
    serials = np.asarray(frame_serials, dtype=np.int64).ravel()
    frames = np.asarray(frames)
    f = serials.shape[0]
    if frames.shape != (f, *frame_shape):
        raise ValueError(f"frames must have shape {(f, *frame_shape)}, got {frames.shape}")
    if not np.can_cast(frames.dtype, frame_dtype, casting="same_kind"):
        raise ValueError(f"frames dtype {frames.dtype} cannot be stored as {frame_dtype}")
    if f > 1 and np.any(np.diff(serials) <= 0):
        raise ValueError("frame_serials must be strictly increasing")
    obs_refs = np.asarray(obs_refs, dtype=np.int64)
    t = obs_refs.shape[0] if obs_refs.ndim == 2 else -1
    next_obs_refs = np.asarray(next_obs_refs, dtype=np.int64)
    for name, x in (("obs_refs", obs_refs), ("next_obs_refs", next_obs_refs)):
        if x.shape != (t, stack):
            raise ValueError(f"{name} must have shape (T, {stack}), got {x.shape}")
    cols = {}
    for name, x, dt in (("actions", actions, np.int64), ("returns", returns, np.float32),
                        ("discounts", discounts, np.float32), ("dones", dones, bool),
                        ("priorities", priorities, np.float64),
                        ("agents", np.zeros(t if t > 0 else 0) if agents is None else agents, np.int16)):
        cols[name] = np.asarray(x, dtype=dt).ravel()
        if cols[name].shape != (t,):
            raise ValueError(f"{name} must have shape ({t},), got {np.shape(x)}")
    if not np.all(np.isfinite(cols["priorities"])):
        raise ValueError("priorities must be finite")
    return serials, frames, obs_refs, next_obs_refs, cols


# Bytes per transition slot besides frames: refs 2*stack*int64 + min_g, tid, action (int64)
# + return, discount (float32) + done, valid (bool).
def _slot_bytes(stack: int) -> int:
    return 2 * stack * 8 + 3 * 8 + 2 * 4 + 2 + 2  # ... + the signal index (int16)


class _ReplayState:
    """PrioritizedReplay's checkpoint: its exact contents as numpy arrays and back, and its sampler's
    random stream (kept in checkpoints even without the contents)."""

    def rng_state(self) -> dict:
        """The sampler's random stream (JSON-able): checkpoints keep it even without the contents."""
        with self._lock:
            return self._rng.bit_generator.state

    def set_rng_state(self, state: dict) -> None:
        with self._lock:
            self._rng.bit_generator.state = state

    def _layout(self) -> np.ndarray:
        return np.array([self.capacity, self.frame_capacity, self.stack, self.ref_window,
                         *self.frame_shape], dtype=np.int64)

    def state_dict(self) -> dict[str, np.ndarray]:
        """Exact contents (frames, transitions, priorities, actor tables, RNG) as numpy copies."""
        with self._lock:
            return self._state_dict()

    def _state_dict(self) -> dict[str, np.ndarray]:
        ids = sorted(self._actors)
        rng = json.dumps(self._rng.bit_generator.state).encode()
        return {
            "layout": self._layout(),
            "frame_dtype": np.frombuffer(self.frame_dtype.str.encode(), dtype=np.uint8).copy(),
            "frames": self._frames.copy(),
            "counters": np.array([self._frame_count, self._trans_count, self.skipped], dtype=np.int64),
            "refs": self._refs.copy(),
            "min_g": self._min_g.copy(),
            "tid": self._tid.copy(),
            "actions": self._actions.copy(),
            "returns": self._returns.copy(),
            "discounts": self._discounts.copy(),
            "dones": self._dones.copy(),
            "valid": self._valid.copy(),
            "agents": self._agents.copy(),
            "priorities": self._tree.priorities(),
            "actor_ids": np.array(ids, dtype=np.int64),
            "actor_serials": np.array([self._actors[a][0] for a in ids], dtype=np.int64).reshape(-1, self.ref_window),
            "actor_g": np.array([self._actors[a][1] for a in ids], dtype=np.int64).reshape(-1, self.ref_window),
            "actor_newest": np.array([self._actors[a][2] for a in ids], dtype=np.int64),
            "rng_state": np.frombuffer(rng, dtype=np.uint8).copy(),
        }

    def load_state_dict(self, d: dict[str, np.ndarray]) -> None:
        """Restore from state_dict(); the layout (capacity, frame shape/dtype, stack, ...) must match.
        alpha/beta/eps stay as constructed (stored priorities are already transformed)."""
        with self._lock:
            self._load_state_dict(d)

    def _load_state_dict(self, d: dict[str, np.ndarray]) -> None:
        if not np.array_equal(np.asarray(d["layout"]), self._layout()):
            raise ValueError(f"state_dict layout {list(d['layout'])} != this replay's {list(self._layout())}")
        dtype = bytes(np.asarray(d["frame_dtype"], dtype=np.uint8)).decode()
        if np.dtype(dtype) != self.frame_dtype:
            raise ValueError(f"state_dict frame_dtype {dtype} != {self.frame_dtype}")
        self._frames[...] = d["frames"]
        self._frame_count, self._trans_count, self.skipped = (int(x) for x in d["counters"])
        for name in ("refs", "min_g", "tid", "actions", "returns", "discounts", "dones", "valid"):
            getattr(self, "_" + name)[...] = d[name]
        self._agents[...] = d["agents"] if "agents" in d else 0  # replays saved before networks: one signal
        self._tree = SumTree(self.capacity)
        self._tree.update(np.arange(self.capacity), np.asarray(d["priorities"]))
        self._n_valid = int(self._valid.sum())
        live = self._min_g[self._valid]
        self._min_live_g = int(live.min()) if live.size else np.iinfo(np.int64).max
        self._actors = {
            int(a): [np.array(s, dtype=np.int64), np.array(g, dtype=np.int64), int(n)]
            for a, s, g, n in zip(d["actor_ids"], d["actor_serials"], d["actor_g"], d["actor_newest"])
        }
        self._rng = np.random.default_rng()
        self._rng.bit_generator.state = json.loads(bytes(np.asarray(d["rng_state"], dtype=np.uint8)).decode())


class PrioritizedReplay(_ReplayState):
    """Proportional prioritized replay of n-step transitions whose observations are stacks of
    de-duplicated frames sent by several actors.

    Actors number their frames with a per-actor serial (int64, increasing across episodes) and send
    batches of new frames plus transitions whose obs/next_obs stacks reference serials of this or
    earlier batches of the same actor, at most `ref_window` serials behind its newest one.
    Vector observations: frame_shape=(d,), frame_dtype=np.float32, stack=1.
    """

    def __init__(
        self,
        capacity: int,
        frame_shape: tuple[int, ...],
        frame_dtype: np.dtype | type = np.uint8,
        stack: int = 4,
        alpha: float = 0.6,
        beta: float = 0.4,
        eps: float = 1e-6,
        seed: int = 0,
        frames_per_transition: float = 1.05,
        ref_window: int = 256,
        prefault: bool = False,
    ) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        if stack < 1:
            raise ValueError(f"stack must be >= 1, got {stack}")
        if frames_per_transition < 1.0:
            raise ValueError(f"frames_per_transition must be >= 1, got {frames_per_transition}")
        if ref_window < 2 * stack:
            raise ValueError(f"ref_window must be >= 2*stack={2 * stack}, got {ref_window}")
        self.capacity = int(capacity)
        self.frame_shape = tuple(int(s) for s in frame_shape)
        self.frame_dtype = np.dtype(frame_dtype)
        self.stack = int(stack)
        self.alpha, self.beta, self.eps = float(alpha), float(beta), float(eps)
        self.ref_window = int(ref_window)
        # Slack beyond one frame per transition: episode-final frames and cross-actor lag.
        self.frame_capacity = int(math.ceil(frames_per_transition * self.capacity))
        self._rng = np.random.default_rng(seed)

        self._frames = np.zeros((self.frame_capacity, *self.frame_shape), dtype=self.frame_dtype)
        # prefault: the frame ring's pages faulted in by a thread (contents kept), so that the first
        # minutes' writes do not each wait for the kernel to zero a fresh page (apex.prefault)
        self.prefaulted = threading.Event()
        self.prefault_ok: bool | None = None
        if prefault:
            def run() -> None:
                self.prefault_ok = populate(self._frames)
                self.prefaulted.set()
            threading.Thread(target=run, name="replay-prefault", daemon=True).start()
        self._frame_count = 0  # global frames ever added; next frame gets g = _frame_count
        c = self.capacity
        self._refs = np.full((c, 2 * self.stack), -1, dtype=np.int64)  # g of obs then next_obs
        self._min_g = np.zeros(c, dtype=np.int64)
        self._tid = np.full(c, -1, dtype=np.int64)  # global transition id held by each slot
        self._actions = np.zeros(c, dtype=np.int64)
        self._returns = np.zeros(c, dtype=np.float32)
        self._discounts = np.zeros(c, dtype=np.float32)
        self._dones = np.zeros(c, dtype=bool)
        self._valid = np.zeros(c, dtype=bool)
        self._agents = np.zeros(c, dtype=np.int16)  # which signal of its simulation a transition is of
        self._tree = SumTree(c)
        self._trans_count = 0  # global transitions ever stored
        self._n_valid = 0
        self._min_live_g = np.iinfo(np.int64).max  # lower bound of min_g over valid slots
        # actor_id -> [serial table (L,), g table (L,), newest serial]
        self._actors: dict[int, list] = {}
        self.skipped = 0  # transitions rejected by add() for unknown / too-old references
        self._lock = threading.Lock()  # add / sample / update_priorities may run in different threads

    # ------------------------------------------------------------------ sizes
    def __len__(self) -> int:
        """Number of sampleable (valid) transitions."""
        return self._n_valid

    @property
    def frames_added(self) -> int:
        """Frames ever added (the next frame's global index); the ring has been written through once
        this reaches frame_capacity."""
        return self._frame_count

    def bytes_per_transition(self) -> float:
        """Actually allocated bytes (frames, transition ring, sum tree, actor tables) / capacity."""
        arrays = (self._frames, self._refs, self._min_g, self._tid, self._actions, self._returns,
                  self._discounts, self._dones, self._valid, self._agents)
        total = sum(a.nbytes for a in arrays) + self._tree.nbytes
        total += sum(t[0].nbytes + t[1].nbytes for t in self._actors.values())
        return total / self.capacity

    @staticmethod
    def estimate_bytes(
        capacity: int,
        frame_shape: tuple[int, ...],
        stack: int = 4,
        dtype: np.dtype | type = np.uint8,
        frames_per_transition: float = 1.05,
    ) -> int:
        """Total bytes a replay of this capacity allocates (excluding the small actor tables)."""
        frame_bytes = int(np.prod(frame_shape)) * np.dtype(dtype).itemsize
        n_frames = int(math.ceil(frames_per_transition * capacity))
        tree_leaves = 1 << max(0, (int(capacity) - 1).bit_length())
        return n_frames * frame_bytes + capacity * _slot_bytes(stack) + 2 * tree_leaves * 8

    # ------------------------------------------------------------------ add
    def _actor(self, actor_id: int) -> list:
        if actor_id not in self._actors:
            self._actors[actor_id] = [np.full(self.ref_window, -1, dtype=np.int64),
                                      np.full(self.ref_window, -1, dtype=np.int64), -1]
        return self._actors[actor_id]

    def add(
        self,
        actor_id: int,
        frame_serials: np.ndarray,
        frames: np.ndarray,
        obs_refs: np.ndarray,
        next_obs_refs: np.ndarray,
        actions: np.ndarray,
        returns: np.ndarray,
        discounts: np.ndarray,
        dones: np.ndarray,
        priorities: np.ndarray,
        agents: np.ndarray | None = None,
    ) -> int:
        """Store an actor's new frames and its n-step transitions; return how many were added.

        frame_serials int64[F] strictly increasing, frames [F, *frame_shape];
        obs_refs / next_obs_refs int64[T, stack] frame serials (oldest first);
        actions int64[T]; returns float32[T] n-step returns; discounts float32[T] gamma**k;
        dones bool[T]; priorities float32[T] the actor's |td| (stored as (|td| + eps) ** alpha);
        agents int[T] the signal each transition is of (in a network; default 0). `actor_id` names
        the frame stream: one per signal of an actor, whose frames its transitions reference.
        Transitions referencing unknown, too old or overwritten frames are skipped (self.skipped).
        A batch whose first serial is not above the actor's newest is taken as an actor restart.
        """
        with self._lock:
            return self._add(actor_id, frame_serials, frames, obs_refs, next_obs_refs, actions, returns,
                             discounts, dones, priorities, agents)

    def _add(self, actor_id, frame_serials, frames, obs_refs, next_obs_refs, actions, returns, discounts, dones,
             priorities, agents) -> int:
        actor_id = int(actor_id)
        serials, frames, obs_refs, next_obs_refs, cols = _checked_batch(
            self.frame_shape, self.frame_dtype, self.stack, frame_serials, frames, obs_refs, next_obs_refs,
            actions, returns, discounts, dones, priorities, agents)
        f, t = serials.shape[0], obs_refs.shape[0]

        # 1) frames: append to the ring and to this actor's serial table.
        table = self._actor(actor_id)
        if f and serials[0] <= table[2]:
            table[0].fill(-1)  # serial went backwards: actor restarted, forget its old frames
            table[2] = -1
        if f:
            g = self._frame_count + np.arange(f, dtype=np.int64)
            first = max(0, f - self.frame_capacity)  # earlier ones would self-overwrite
            self._write_frames((self._frame_count + first) % self.frame_capacity, frames[first:])
            self._frame_count += f
            slot = serials % self.ref_window
            table[0][slot], table[1][slot] = serials, g
            table[2] = int(serials[-1])
        cutoff = self._frame_count - self.frame_capacity  # frames with g < cutoff are gone
        if cutoff > self._min_live_g:
            self._drop_stale(cutoff)
        if t == 0:
            return 0

        # 2) resolve serial references to global frame indices.
        refs = np.concatenate([obs_refs, next_obs_refs], axis=1)
        slot = refs % self.ref_window
        g_refs = table[1][slot]
        ok = (refs >= 0) & (table[0][slot] == refs) & (refs > table[2] - self.ref_window)
        ok &= g_refs >= cutoff
        good = ok.all(axis=1)
        self.skipped += int(t - good.sum())
        k = int(good.sum())
        if k == 0:
            return 0
        sel = np.flatnonzero(good)[-self.capacity:]  # more than capacity: keep the newest
        k = sel.size

        # 3) transitions: FIFO ring, overwriting (evicting) the oldest.
        tid = self._trans_count + np.arange(k, dtype=np.int64)
        pos = tid % self.capacity
        self._n_valid -= int(self._valid[pos].sum())
        self._refs[pos] = g_refs[sel]
        self._min_g[pos] = g_refs[sel].min(axis=1)
        self._tid[pos] = tid
        self._actions[pos] = cols["actions"][sel]
        self._returns[pos] = cols["returns"][sel]
        self._discounts[pos] = cols["discounts"][sel]
        self._dones[pos] = cols["dones"][sel]
        self._agents[pos] = cols["agents"][sel]
        self._valid[pos] = True
        self._n_valid += k
        self._tree.update_range(self._trans_count, self._priority(cols["priorities"][sel]))  # the leaves at pos
        self._trans_count += k
        self._min_live_g = min(self._min_live_g, int(self._min_g[pos].min()))
        return k

    def _write_frames(self, start: int, frames: np.ndarray) -> None:
        """Frames into the ring from slot `start` on, wrapping at its end (two slice copies at most)."""
        first = min(len(frames), self.frame_capacity - start)
        self._frames[start : start + first] = frames[:first]
        if first < len(frames):
            self._frames[: len(frames) - first] = frames[first:]

    def _priority(self, td: np.ndarray) -> np.ndarray:
        return (np.abs(td) + self.eps) ** self.alpha

    def _drop_stale(self, cutoff: int) -> None:
        """Invalidate every transition whose oldest frame was overwritten (g < cutoff).

        O(capacity), but only run when the cutoff passes the lower bound of live frame indices,
        which is rare when frames_per_transition leaves slack."""
        stale = np.flatnonzero(self._valid & (self._min_g < cutoff))
        if stale.size:
            self._valid[stale] = False
            self._n_valid -= stale.size
            self._tree.update(stale, np.zeros(stale.size))
        live = self._min_g[self._valid]
        self._min_live_g = int(live.min()) if live.size else np.iinfo(np.int64).max

    # ------------------------------------------------------------------ sample / priorities
    def sample(self, batch_size: int, beta: float | None = None,
               frames_out: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Draw a stratified prioritized batch.

        Returns obs, next_obs (B, stack, *frame_shape) rebuilt from the frame store, actions,
        returns (n-step), discounts (gamma**k), dones, weights (importance weights
        (N * P(i)) ** -beta divided by the batch maximum) and indices (global transition ids, to
        pass back to update_priorities). frames_out, a C-contiguous (B, 2*stack, *frame_shape)
        array of the frame dtype (a pinned host buffer, say), receives the stacks (obs then
        next_obs along axis 1); obs and next_obs are then views of it.
        """
        batch_size = int(batch_size)
        if frames_out is not None:
            want = (batch_size, 2 * self.stack, *self.frame_shape)
            if frames_out.shape != want or frames_out.dtype != self.frame_dtype or not frames_out.flags.c_contiguous:
                raise ValueError(f"frames_out must be a C-contiguous {self.frame_dtype} array of shape {want}, "
                                 f"got {frames_out.dtype} {frames_out.shape}")
        beta = self.beta if beta is None else float(beta)
        with self._lock:
            drawn = self._draw(batch_size, beta)
        g = drawn.pop("g")
        frames = self._gather(g, frames_out)  # the big copy, outside the lock
        with self._lock:
            if int(g.min()) < self._frame_count - self.frame_capacity:  # an add() overwrote one meanwhile
                drawn = self._draw(batch_size, beta)
                frames = self._gather(drawn.pop("g"), frames_out)
        return {"obs": frames[:, : self.stack], "next_obs": frames[:, self.stack :], **drawn}

    def _draw(self, batch_size: int, beta: float) -> dict[str, np.ndarray]:
        """Positions, frame indices and columns of a prioritized batch (with the lock held)."""
        if self._n_valid == 0:
            raise ValueError("cannot sample from an empty replay")
        pos = self._tree.sample(batch_size, self._rng)
        probs = self._tree.priorities(pos) / self._tree.total
        weights = (self._n_valid * probs) ** (-beta)  # N cancels in the max-normalization below
        return {
            "g": self._refs[pos],  # (B, 2*stack) global frame indices
            "actions": self._actions[pos].copy(),
            "returns": self._returns[pos].copy(),
            "discounts": self._discounts[pos].copy(),
            "dones": self._dones[pos].copy(),
            "agents": self._agents[pos].astype(np.int64),
            "weights": (weights / weights.max()).astype(np.float32),
            "indices": self._tid[pos].copy(),
        }

    def _gather(self, g: np.ndarray, out: np.ndarray | None) -> np.ndarray:
        """The frames at global indices g: (B, 2*stack, *frame_shape), into `out` if given."""
        refs = g % self.frame_capacity
        if out is None:
            return self._frames[refs]
        return np.take(self._frames, refs, axis=0, out=out, mode="clip")  # clip: unbuffered; refs are in range

    def update_priorities(self, indices: np.ndarray, td_errors: np.ndarray) -> None:
        """Set p = (|td| + eps) ** alpha for sampled transitions (indices from sample()).

        Ids whose slot has since been overwritten or invalidated are ignored, so a late update
        never re-prioritizes a different transition."""
        tid = np.asarray(indices, dtype=np.int64).ravel()
        td = np.asarray(td_errors, dtype=np.float64).ravel()
        if tid.shape != td.shape:
            raise ValueError(f"indices shape {tid.shape} != td_errors shape {td.shape}")
        if not np.all(np.isfinite(td)):
            raise ValueError("td_errors must be finite")
        pos = tid % self.capacity
        prio = self._priority(td)
        with self._lock:
            live = (tid >= 0) & (self._tid[pos] == tid) & self._valid[pos]
            self._tree.update(pos[live], prio[live])
