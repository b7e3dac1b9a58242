"""The report: a run folder -> report/index.md, index.html and PNG figures (issue 8).

``build_report(run_dir, baseline=None, changes_md=None, extra_sections=None)`` is the entry;
``trajbench report RUN_DIR`` calls :func:`report.build.cmd_report`.
"""


def build_report(*args, **kwargs):
    from .build import build_report as _b

    return _b(*args, **kwargs)


__all__ = ["build_report"]
