"""Typed errors of the planner package; command-line tools turn them into one-line messages."""


class PlannerError(Exception):
    """Base class of every error this package raises on purpose."""


class ScenarioError(PlannerError, ValueError):
    """A scenario or mission file is unreadable or breaks the contract.

    The message names the file, the key (dotted path) and the offending value.
    """

    def __init__(self, key: str, problem: str, value: object = None, *, source: str = ''):
        self.key = key
        self.problem = problem
        self.value = value
        self.source = source
        where = f'{source}: ' if source else ''
        shown = '' if value is None else f' (got {_short(value)})'
        super().__init__(f'{where}{key}: {problem}{shown}')


def _short(value: object, limit: int = 80) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + '...'
