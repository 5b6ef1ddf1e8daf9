"""Experiments and demos, each runnable from the ``beast`` command line."""
