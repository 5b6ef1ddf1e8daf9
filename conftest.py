"""Root pytest configuration: skip modules whose optional extra is not installed."""

import importlib.util

collect_ignore_glob = []
if importlib.util.find_spec("gym_aloha") is None:  # the [sim] extra
    collect_ignore_glob.append("src/beast/envs/*")
