"""The package's public API: ``mdmp_drake.solve`` and ``mdmp_drake.verify`` are the functions,
whatever has been imported before."""

import subprocess
import sys
import textwrap

#: Wall-clock limit of the subprocess (two solves of a one-obstacle scene), in seconds.
SUBPROCESS_TIMEOUT = 300

#: The issue's example, run in a fresh interpreter so that no earlier import hides the problem:
#: the first call once imported the submodule ``mdmp_drake.solve`` over the function.
EXAMPLE = textwrap.dedent("""
    import inspect
    import mdmp_drake
    s = mdmp_drake.scenes.load("one_obstacle")
    mdmp_drake.solve(s)
    r = mdmp_drake.solve(s)
    import mdmp_drake.verify
    from mdmp_drake.verify import format_violations
    v = mdmp_drake.verify(s, r.trajectory, r.displacements())
    print(r.status, v.feasible, inspect.isfunction(mdmp_drake.solve),
          inspect.isfunction(mdmp_drake.verify), callable(format_violations))
""")


def test_issue_example_solves_twice_and_verifies():
    out = subprocess.run([sys.executable, "-c", EXAMPLE], capture_output=True, text=True,
                         timeout=SUBPROCESS_TIMEOUT)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["feasible", "True", "True", "True", "True"], out.stdout


def test_scenes_docstring_lists_every_bundled_scene():
    from mdmp_drake import scenes

    listed = " ".join(scenes.__doc__.split())
    assert str(scenes.names()) in listed, listed
