"""The ``hils`` command (one entry point, ``hils.cli:main``; ``python -m hils`` is the same).

Its commands, by module: ``offline`` (simulate, study stability), ``runs`` (run, compile,
serve), ``test_command`` (test), ``study_command`` (study run, study check),
``calibrate_command`` (calibrate), ``cycle_command`` (cycle import, cycle channels), ``host``
(bench virtual, rt check), ``live`` (live gateway), ``users`` (user create/password/list);
``group`` is the group itself and its rule that a bad argument gives one ``error:`` line and
exit code 2.
"""

from __future__ import annotations

from . import (  # noqa: F401 (each registers its commands on ``main``)
    calibrate_command,
    cycle_command,
    host,
    live,
    offline,
    runs,
    study_command,
    test_command,
)
from .group import main
from .runs import _redact_tokens
from .users import user

main.add_command(user)

__all__ = ["_redact_tokens", "main"]

if __name__ == "__main__":
    main()
