"""Finger refinement: close each finger until it is within ``touch_distance`` of an object.

A discrete sweep, as in DDGC: the three flexion DOFs go through ``n_steps`` values from open to
their limit together (the coupling sets each distal joint); for every finger the first value at
which one of its grasping-side points comes within ``touch_distance`` of a scene object's
surface samples is found, then a second sweep of ``fine_steps`` values over the coarse step
before it gives the flexion (12 × 8 steps resolve 1.6°, for the cost of 20). Differences from
the original code (``docs/reference/ddgc-and-multifingan.md`` §7 item 6): a finger already within
reach when open keeps flexion 0 (a solution, not a failure), and every scene object stops
a finger, not only the target. A finger that touches nothing stays open; the harness's
autograsp then closes it. The chosen flexions carry no gradient (they are an argmin); spread and
pose do, through the FK evaluated afterwards by the caller.
"""

from __future__ import annotations

import torch

from ddgc_model.geometry import PosedHand

__all__ = ["FingerRefinement", "TABLE_CONTACT"]

#: m: a finger stops this close to the table top (the touch distance would stop the fingertips
#: of a hand over a small object short of it); inference and, with ``refine_table``, training
TABLE_CONTACT = 1e-3


class FingerRefinement:
    """``refine(world_T_hand (B, 4, 4), spread (B,), scene_points (B, M, 3), table_height=None)``
    -> ``dofs (B, 4)`` (spread clamped onto its limits, with its gradient inside them; flexions
    detached) and ``touched (B, 3) bool``.

    scene_points: surface samples of the scene's objects in the world frame; pad unused rows
    with far-away points (e.g. 1e3), they never touch. table_height: ``(B,)`` or a float, the
    table top per grasp (None: no table).
    """

    def __init__(self, posed: PosedHand, touch_distance: float = 0.01, n_steps: int = 12,
                 fine_steps: int = 8, chunk: int = 32) -> None:
        self.posed = posed
        self.touch_distance = float(touch_distance)
        self.n_steps = int(n_steps)
        self.fine_steps = int(fine_steps)
        self.chunk = int(chunk)
        sets = posed.sets
        self._finger_links = sets.finger_links
        self._finger_dof = sets.finger_dof

    def _touch(self, world_T_hand: torch.Tensor, spread: torch.Tensor, flex: torch.Tensor,
               scene_points: torch.Tensor, table: torch.Tensor | None = None) -> torch.Tensor:
        """``flex (B, K, 3)`` candidate flexions per finger -> ``(B, K, 3) bool``: the finger is
        within reach of a scene point (or of the table top ``table (B,)``) at that flexion."""
        B, K, _ = flex.shape
        dofs = torch.zeros(B, K, 4, dtype=spread.dtype, device=spread.device)
        dofs[:, :, 0] = spread[:, None]
        for f, d in enumerate(self._finger_dof):
            dofs[:, :, d] = flex[:, :, f]
        links = self.posed.fk.forward_kinematics(dofs.reshape(B * K, 4))
        T = world_T_hand[:, None, None] @ links.reshape(B, K, -1, 4, 4)   # (B, K, L, 4, 4)
        out = []
        for link_ids in self._finger_links:
            pts = torch.cat([self.posed.sweep[li] @ T[:, :, li, :3, :3].transpose(-1, -2)
                             + T[:, :, li, None, :3, 3] for li in link_ids], dim=2)  # (B, K, S, 3)
            S = pts.shape[2]
            d = torch.cdist(pts.reshape(B, K * S, 3), scene_points).amin(-1).reshape(B, K, S)
            if table is not None:  # height above the table top; negative under it
                d = torch.minimum(d, pts[..., 2] - table[:, None, None])
            out.append((d < self.touch_distance).any(-1))
        return torch.stack(out, dim=-1)

    @staticmethod
    def _first(touch: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """First True along dim 1 of ``(B, K, 3)`` (0 where none) and whether there is one."""
        return torch.argmax(touch.to(torch.int8), dim=1), touch.any(dim=1)

    def _flexions(self, world_T_hand: torch.Tensor, spread: torch.Tensor, scene_points: torch.Tensor,
                  table: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """Coarse sweep over the whole range, then a fine sweep over the step before the first touch."""
        B = world_T_hand.shape[0]
        hi = self.posed.fk.dof_upper[list(self._finger_dof)]            # (3,)
        u = torch.linspace(0.0, 1.0, self.n_steps, dtype=spread.dtype, device=spread.device)
        coarse = (u[:, None] * hi[None]).expand(B, -1, -1)               # (B, K, 3)
        first, hit = self._first(self._touch(world_T_hand, spread, coarse, scene_points, table))
        step = hi / (self.n_steps - 1)
        lo = (first - 1).clamp_min(0) * step                              # (B, 3)
        v = torch.linspace(0.0, 1.0, self.fine_steps + 1, dtype=spread.dtype, device=spread.device)[1:]
        fine = lo[:, None] + v[None, :, None] * step                     # (B, Kf, 3), ends at the touch
        f_first, _ = self._first(self._touch(world_T_hand, spread, fine, scene_points, table))
        at_fine = torch.gather(fine, 1, f_first[:, None]).squeeze(1)
        flex = torch.where(first == 0, torch.zeros_like(lo), at_fine)  # within reach when open: 0
        return torch.where(hit, flex, torch.zeros_like(flex)), hit

    def __call__(self, world_T_hand: torch.Tensor, spread: torch.Tensor, scene_points: torch.Tensor,
                 table_height: torch.Tensor | float | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        B = world_T_hand.shape[0]
        spread = torch.clamp(spread, self.posed.fk.dof_lower[0], self.posed.fk.dof_upper[0])
        table = None
        if table_height is not None:
            table = torch.as_tensor(table_height, dtype=spread.dtype, device=spread.device).expand(B)
        flex_parts, touch_parts = [], []
        with torch.no_grad():
            for s in range(0, B, self.chunk):
                f, t = self._flexions(world_T_hand[s:s + self.chunk].detach(),
                                      spread[s:s + self.chunk].detach(), scene_points[s:s + self.chunk],
                                      None if table is None else table[s:s + self.chunk])
                flex_parts.append(f)
                touch_parts.append(t)
        flex = torch.cat(flex_parts) if flex_parts else spread.new_zeros(0, 3)
        cols = [spread[:, None]] + [None] * 3
        for f, d in enumerate(self._finger_dof):
            cols[d] = flex[:, f:f + 1]
        return torch.cat(cols, dim=1), torch.cat(touch_parts) if touch_parts else flex.bool()
