"""``pcaimit server start|stop|status``: a Prefect server kept for this folder's runs
(:mod:`pcaimit_flows.kept_server`)."""

from __future__ import annotations

import argparse
import os
import time

__all__ = ["EXIT_NOT_RUNNING", "server_command"]

#: Exit status of ``pcaimit server status`` when no kept server runs.
EXIT_NOT_RUNNING = 3


def server_command(args: argparse.Namespace) -> int:
    """Start, stop or describe the kept server of the folder's Prefect home."""
    from ..kept_server import find_kept_server, record_path, start_kept_server, stop_kept_server

    if args.action == "start":
        kept, new = start_kept_server(args.idle_minutes)
        idle = (
            "never stops by itself"
            if kept.idle_minutes == 0
            else (f"stops after {kept.idle_minutes:g} minutes without a run")
        )
        outside = os.environ.get("PREFECT_API_URL")
        if outside:
            print(
                f"note: PREFECT_API_URL is set ({outside}): pcaimit run uses that server, not "
                "this one, until it is unset"
            )
        print(
            f"{'started' if new else 'already running'}: Prefect server {kept.api_url} "
            f"(pid {kept.pid}, Prefect {kept.prefect}) for the runs in this folder; it {idle}, "
            "or with: pcaimit server stop"
        )
        return 0
    if args.action == "stop":
        gone = stop_kept_server()
        print(f"stopped: Prefect server {gone.api_url}" if gone else "no kept Prefect server runs")
        return 0
    found = find_kept_server()
    if found is None:
        print(f"no kept Prefect server runs for this folder ({record_path()})")
        return EXIT_NOT_RUNNING
    up = time.time() - found.started
    timeout = "none" if found.idle_minutes == 0 else f"{found.idle_minutes:g} min"
    print(
        f"Prefect server {found.api_url} (pid {found.pid}, Prefect {found.prefect}), up "
        f"{up / 60:.1f} min, idle timeout {timeout}"
    )
    return 0
