"""The entry point every ``ntt-*`` tool shares: ``@ntt_main("<config>")`` in place of ``@hydra.main``.

* A single run that fails with a user mistake (a ``ValueError``: bad data, a config refused by
  :func:`ntt.lit.config.check_config` or by a configured class as Hydra builds it, an unreadable
  checkpoint) prints one line
  ``<tool>: error: <message>`` to stderr and exits with status 1, not a traceback; other exceptions
  (bugs) keep Hydra's traceback. ``HYDRA_FULL_ERROR=1`` shows the traceback of a user mistake too.
* In a multirun (``-m``) a failing job does not stop the sweep: its traceback goes to its own log
  (``<job dir>/<task>.log``), ``on_failure(cfg, err)`` may record it (ntt-train: a ``status=failed``
  row in the sweep's results table), and after the last job every failed job is listed on stderr
  and the tool exits with status 1. A failed job returns None, which the Optuna sweeper records
  as a failed trial; the list is written also when the sweeper then stops with its own error.
"""

from __future__ import annotations

import functools
import logging
import os
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.errors import InstantiationException
from hydra.types import RunMode
from omegaconf import DictConfig

from ntt.data.errors import CacheError
from ntt.paths import conf_dir
from ntt.scenario.errors import DataError

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class FailedJob:
    """One failed job of a sweep: its number, overrides, one-line error and log file."""

    num: int
    overrides: str
    error: str
    log_file: str


def one_line(err: BaseException) -> str:
    """The user-facing message of ``err``: its text (first line), plus the switch that skips a bad
    scene for a :class:`DataError` of a scene."""
    text = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
    if isinstance(err, DataError) and not isinstance(err, CacheError):
        text += " (data.skip_bad=true leaves bad scenes out of the build, listed in its manifest)"
    return text


def user_mistake(err: BaseException) -> str | None:
    """The one-line message of a user mistake, None for another error: a ``ValueError``, or one
    that a configured class raised while Hydra instantiated it (named by its config key)."""
    if isinstance(err, ValueError):
        return one_line(err)
    if isinstance(err, InstantiationException) and isinstance(err.__cause__, ValueError):
        key = re.search(r"full_key: (\S+)", str(err))
        return (f"{key.group(1)}: " if key else "") + one_line(err.__cause__)
    return None


def is_multirun() -> bool:
    return HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN


def _job_log() -> str:
    handlers = [h for h in logging.getLogger().handlers if isinstance(h, logging.FileHandler)]
    return handlers[0].baseFilename if handlers else str(Path(HydraConfig.get().runtime.output_dir))


def ntt_main(config_name: str, on_failure: Callable[[DictConfig, BaseException], None] | None = None):
    """Decorate the task function ``f(cfg)`` of a tool whose root config is ``conf/<config_name>.yaml``;
    returns the console-script entry point (see the module doc)."""

    def decorate(task: Callable[[DictConfig], Any]) -> Callable[[], None]:
        failed: list[FailedJob] = []

        @functools.wraps(task)
        def job(cfg: DictConfig) -> Any:
            try:
                return task(cfg)
            except Exception as err:
                if is_multirun():
                    hc = HydraConfig.get()
                    log.exception("job #%s failed", hc.job.num)
                    failed.append(
                        FailedJob(hc.job.num, " ".join(hc.overrides.task), one_line(err), _job_log())
                    )
                    if on_failure is not None:
                        on_failure(cfg, err)
                    return None
                message = user_mistake(err)
                if message is None or os.environ.get("HYDRA_FULL_ERROR") == "1":
                    raise
                sys.stderr.write(f"{Path(sys.argv[0]).name}: error: {message}\n")
                raise SystemExit(1) from None

        hydra_main = hydra.main(config_path=str(conf_dir()), config_name=config_name, version_base="1.3")(job)

        @functools.wraps(task)
        def main() -> None:
            try:
                hydra_main()
            finally:  # also when the sweeper itself stops (an Optuna search whose every trial failed)
                if failed:
                    lines = [f"{Path(sys.argv[0]).name}: {len(failed)} job(s) failed:"]
                    lines += [f"  #{f.num} [{f.overrides}]: {f.error} (log: {f.log_file})" for f in failed]
                    sys.stderr.write("\n".join(lines) + "\n")
            if failed:
                raise SystemExit(1)

        return main

    return decorate
