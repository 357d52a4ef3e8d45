"""`bigrasp serve`: the retrain flow as a scheduled Prefect deployment served from this process.

It needs a running Prefect server (served deployments on a throwaway ephemeral server would vanish
with the process). On a laptop::

    prefect server start                      # binds 127.0.0.1:4200
    export PREFECT_API_URL=http://127.0.0.1:4200/api
    bigrasp serve --cron "0 3 * * *" data.objects_per_category=5

The configuration is resolved once, when serving starts, and every scheduled run receives it as its
``cfg`` parameter; restart ``bigrasp serve`` to change it. Runs never overlap (``limit=1``).
"""
from __future__ import annotations

import os

from bigrasp.errors import InputError

DEFAULT_NAME = "bigrasp-retrain"
HOW_TO = "start `prefect server start` and export PREFECT_API_URL=http://127.0.0.1:4200/api"


def api_url() -> str:
    """The Prefect API the deployment goes to; a one-line InputError when none is reachable."""
    url = os.environ.get("PREFECT_API_URL", "").rstrip("/")
    if not url:
        raise InputError("PREFECT_API_URL", f"not set: {HOW_TO}")
    import httpx

    try:
        ok = httpx.get(f"{url}/health", timeout=10).status_code == 200
    except httpx.HTTPError as exc:
        raise InputError(url, f"no Prefect server answers ({type(exc).__name__}): {HOW_TO}") from exc
    if not ok:
        raise InputError(url, f"the Prefect server is not healthy: {HOW_TO}")
    return url


def serve_retrain(cfg: dict, yaml: str = "", cron: str | None = None, interval: float | None = None,
                  name: str = DEFAULT_NAME) -> None:
    """Serve ``retrain_flow`` on a cron schedule (``"0 3 * * *"``) or every ``interval`` seconds,
    until interrupted. Blocks."""
    if bool(cron) == (interval is not None):
        raise InputError("serve", "give exactly one of --cron or --interval")
    if interval is not None and float(interval) <= 0:
        raise InputError("serve --interval", f"must be > 0 seconds, got {interval}")
    if cron:
        _check_cron(cron)
    api_url()
    from prefect.deployments.runner import EntrypointType

    from .retrain import retrain_flow

    schedule = {"cron": cron} if cron else {"interval": float(interval)}
    retrain_flow.serve(name=name, parameters={"cfg": cfg, "config_yaml": yaml}, limit=1,
                       description="bigrasp scheduled re-training with model promotion",
                       tags=["bigrasp", "retrain"], entrypoint_type=EntrypointType.MODULE_PATH,
                       **schedule)


def _check_cron(cron: str) -> None:
    from prefect.client.schemas.schedules import CronSchedule

    try:
        CronSchedule(cron=cron)
    except ValueError as exc:
        raise InputError("serve --cron", f"'{cron}' is not a cron expression (e.g. \"0 3 * * *\")") from exc
