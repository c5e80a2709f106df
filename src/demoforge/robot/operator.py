"""The human in the loop: resets the scene between rollouts and says whether one succeeded.

:class:`ConsoleOperator` asks on the terminal; :class:`ScriptedOperator` is a STAND-IN for
tests that answers from a list. Either may raise
:class:`~demoforge.robot.errors.OperatorAbort` to end the run.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Protocol

from demoforge.robot.errors import OperatorAbort, RobotError


class Operator(Protocol):
    """Someone (or something) that can reset a scene and judge a rollout."""

    def reset_scene(self, request: str) -> None:
        """Do what ``request`` says (place the objects), returning when the scene is ready."""
        ...

    def confirm_success(self, task: str) -> bool:
        """Whether the rollout just finished solved ``task`` (its description)."""
        ...


class ConsoleOperator:
    """Prompts on the terminal; ``q`` at any prompt (or the end of input) aborts the run.

    ``ask`` reads one answer for a prompt (``input`` unless a caller passes another).
    """

    def __init__(self, ask: Callable[[str], str] = input) -> None:
        self.ask = ask

    def _answer(self, prompt: str) -> str:
        try:
            answer = self.ask(prompt).strip().lower()
        except EOFError:  # the terminal (or the piped answers) ended: nobody is there to ask
            raise OperatorAbort("the operator's input ended") from None
        if answer in ("q", "quit"):
            raise OperatorAbort("the operator stopped the run")
        return answer

    def reset_scene(self, request: str) -> None:
        """Show ``request`` and wait for Enter."""
        self._answer(f"{request}\nPress Enter when the scene is ready (q to stop): ")

    def confirm_success(self, task: str) -> bool:
        """Ask until the answer is y or n."""
        prompt = f"Task: {task}\nDid the robot succeed? [y/n, q to stop]: "
        while True:
            answer = self._answer(prompt)
            if answer in ("y", "yes", "n", "no"):
                return answer.startswith("y")
            prompt = f"Please answer y or n, got {answer!r}: "


class ScriptedOperator:
    """A STAND-IN operator for tests: answers success from ``verdicts`` in order.

    It keeps every reset request it was given in ``requests``; ``on_reset`` (optional) runs
    at each reset, e.g. to change what a simulated camera shows.
    """

    def __init__(
        self, verdicts: Iterable[bool] = (), on_reset: Callable[[int], None] | None = None
    ) -> None:
        self._verdicts = list(verdicts)
        self.on_reset = on_reset
        self.requests: list[str] = []
        self.judged = 0

    def reset_scene(self, request: str) -> None:
        """Record the request (and run ``on_reset`` with its number)."""
        self.requests.append(request)
        if self.on_reset is not None:
            self.on_reset(len(self.requests) - 1)

    def confirm_success(self, task: str) -> bool:
        """The next scripted verdict; running out of them is an error."""
        if self.judged >= len(self._verdicts):
            raise RobotError(f"the scripted operator has only {len(self._verdicts)} verdicts")
        self.judged += 1
        return self._verdicts[self.judged - 1]
