"""noisy-il-bench: tasks, experts, noisy datasets, evaluation, suites and the runner."""

import contextlib
import io

# d3rlpy depends on the legacy ``gym`` package, which SB3 imports when present; on import it
# prints a multi-line deprecation notice to stderr.  Import it once with stderr captured so
# the notice does not drown every command's output.
with contextlib.redirect_stderr(io.StringIO()):
    try:
        import gym  # noqa: F401
    except ImportError:
        pass

__version__ = "0.1.0"
