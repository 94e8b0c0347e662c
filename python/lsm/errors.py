"""The exceptions of the lsm module, one per exit code of lsm-runner (README "Exit codes").

    Error                 base class; exit_code says what lsm-runner would have exited with
      InputError          2: invalid input (a scenario, an argument, a State that does not fit)
        ScenarioError     2: a scenario problem, with its position (file, line, column, key_path)
      NumericalError      3: the numbers stopped meaning anything (NaN/Inf, runaway energy)
      OutputError         4: output or I/O failure
        CheckpointError   4: a checkpoint that cannot be used (missing, damaged, other format)
      Interrupted         5: SIGINT/SIGTERM during lsm.run (checkpoint written; resume=True)

Failures the runner calls internal errors (exit 1, a bug) stay RuntimeError.
"""


class Error(Exception):
    """Base class of the lsm module's exceptions."""
    exit_code = 1


class InputError(Error, ValueError):
    """Invalid input (lsm-runner exit code 2)."""
    exit_code = 2


class ScenarioError(InputError):
    """A scenario problem; str() is the CLI's message, FILE:LINE:COLUMN: KEY.PATH: MESSAGE.

    file is the scenario's path (or its display name, or "--set KEY=VALUE" for an override);
    line and column are 1-based, 0 when no position applies; key_path is "" when no key does;
    message is the bare message."""
    exit_code = 2

    def __init__(self, text, file="", line=0, column=0, key_path="", message=""):
        super().__init__(text)
        self.file, self.line, self.column = file, line, column
        self.key_path, self.message = key_path, message


class NumericalError(Error, ArithmeticError):
    """Numerical failure (lsm-runner exit code 3): the message names step, time and cause."""
    exit_code = 3


class OutputError(Error, OSError):
    """Output or I/O failure (lsm-runner exit code 4)."""
    exit_code = 4


class CheckpointError(OutputError):
    """A checkpoint that cannot be used (exit code 4, as lsm-runner --resume with none usable)."""
    exit_code = 4


class Interrupted(Error, KeyboardInterrupt):
    """lsm.run stopped by SIGINT or SIGTERM at a step boundary, its checkpoint written
    (lsm-runner exit code 5); lsm.run(..., resume=True) continues it."""
    exit_code = 5
