"""The protective stop: unexpected contacts of the arm, or of the brick it carries.

A real arm's collision detection stops it where it is when it touches something it must not.
``ContactGuard`` looks at the contacts after physics steps: every step while a motion of an
attempt is guarded (``with guard.watching("carry"): ...``), every 8 steps otherwise (counted in
the ``collisions`` column). A contact during a guarded motion trips the guard; the motion's
follower then stops the arm (``workbench.sim.task``).
"""

from __future__ import annotations

import contextlib

__all__ = ["ContactGuard"]

# unguarded, contacts are only counted: every 8 steps is enough for that
_UNGUARDED_EVERY_STEPS = 8


class ContactGuard:
    """Watches the arm in ``cell`` against the belt, the pedestal it stands on (but the links
    fixed to its base), the placed bricks (``place(brick_id, body)`` tells it of each, and of a
    brick's new body) and obstacles; ``held``: the body the
    fingers hold (its contacts with the arm are the grasp; its own contacts count while it is
    carried high)."""

    def __init__(self, cell):
        self.cell = cell
        self._placed: dict[int, int] = {}  # body -> brick id
        self._brick_bodies: dict[int, int] = {}  # brick id -> body
        self.obstacles: set[int] = {cell.conveyor.body}
        self.held: int | None = None
        self.collisions = 0
        # the first unexpected contact since the guarded motion began (what touched what), the
        # phase it would stop, and the height above which the carried brick's contacts count
        self.contact: str | None = None
        self.phase: str | None = None
        self._carried_above_z: float | None = None

    def place(self, brick_id: int, body: int):
        """A placed brick, or a placed brick's new body (frozen, re-created)."""
        old = self._brick_bodies.pop(brick_id, None)
        self._placed.pop(old, None)
        self._placed[body] = brick_id
        self._brick_bodies[brick_id] = body

    @contextlib.contextmanager
    def watching(self, phase: str, carried_above_z: float | None = None):
        """Guard the motion run inside the block (``phase`` names it in the event). The carried
        brick's contacts count while the tool is above carried_above_z (below, it sets down on
        the layer below and may graze its neighbours)."""
        self.contact, self.phase, self._carried_above_z = None, phase, carried_above_z
        try:
            yield self
        finally:
            self.phase = self._carried_above_z = None

    @property
    def tripped(self) -> bool:
        return self.contact is not None and self.phase is not None

    def trip(self) -> tuple[str, str]:
        """(phase, what touched what) of the contact that tripped the guard; ends the watch."""
        what, phase = self.contact, self.phase
        self.contact = self.phase = None
        return phase, what

    def on_step(self):
        # every step while a motion is guarded: a knock shoves a carried brick past the slip
        # tolerance within a few steps, and the contact, not the slip, is the cause
        if self.phase is not None or self.cell.world.steps % _UNGUARDED_EVERY_STEPS == 0:
            self.check()

    def check(self):
        world, placed = self.cell.world, self._placed
        arm = self.cell.arm
        for other, link in world.contacts(arm.body):
            if other == self.held:
                continue
            # the pedestal: the links that stand on it touch it, any other link must not
            if other in self.obstacles or other in placed or (other == self.cell.pedestal
                                                               and link not in arm.mount_links):
                self._touched(f"arm link {link}", other)
                return
        if self.held is not None and self._carried_above_z is not None \
                and self.cell.arm.tcp_pose()[0][2] > self._carried_above_z:
            other = self.touching(self.held)
            if other is not None:
                self._touched("the carried brick", other)

    def touching(self, body) -> int | None:
        """A placed brick, the pedestal or an obstacle that ``body`` touches, or None (the belt
        does not count: a brick leaves it at the lift)."""
        for other, _ in self.cell.world.contacts(body):
            if other in self._placed or other == self.cell.pedestal or \
                    (other in self.obstacles and other != self.cell.conveyor.body):
                return other
        return None

    def _touched(self, what: str, other: int):
        self.collisions += 1
        if self.contact is None:
            self.contact = f"{what} touched {self._name(other)}"

    def _name(self, body: int) -> str:
        if body == self.cell.conveyor.body:
            return "the belt"
        if body == self.cell.pedestal:
            return "the pedestal"
        return f"placed brick {self._placed[body]}" if body in self._placed else "an obstacle"
