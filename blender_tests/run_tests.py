"""Runs the flatfit Blender tests with pytest inside Blender.

    blender --background --factory-startup --python-exit-code 1 \
        --python blender_tests/run_tests.py -- [pytest args]

Prefer scripts/blender_tests.sh, which also isolates Blender from the user's configuration
(BLENDER_USER_CONFIG / BLENDER_USER_SCRIPTS / BLENDER_USER_DATAFILES in a temp folder).
Without pytest arguments, the whole blender_tests/ folder runs.
"""

import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))


def main() -> int:
    sys.dont_write_bytecode = True  # keep __pycache__ out of addon/ and blender_tests/
    args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    import pytest

    has_target = any(os.path.exists(a.split("::")[0]) for a in args if not a.startswith("-"))
    pytest_args = ["-p", "no:cacheprovider", "--rootdir", HERE] + args
    if not has_target:
        pytest_args.append(HERE)
    return int(pytest.main(pytest_args))


if __name__ == "__main__":
    sys.exit(main())
