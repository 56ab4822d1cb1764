"""Errors that name the bad input and say how to fix it."""

from __future__ import annotations


class TegRosError(Exception):
    """Base class of every error teg_ros reports to a user."""


class InputError(TegRosError):
    """A user input (file, name, parameter, message) is invalid.

    The message names the input and the fix; the CLI prints it on one line and exits 2.
    """

    def __init__(self, input_name: str, problem: str, fix: str = "") -> None:
        self.input_name = input_name
        self.problem = problem
        self.fix = fix
        text = f"{input_name}: {problem}"
        if fix:
            text += f" ({fix})"
        super().__init__(text)

    def __reduce__(self):  # pickles with its three parts (graph.run_graph_in_child sends it)
        return (type(self), (self.input_name, self.problem, self.fix))
