"""Progress of long jobs: plain lines when the output is a log file."""


def test_progress_is_plain_lines_in_a_log_file():
    import io

    from beast._progress import JobProgress

    log = io.StringIO()  # not a terminal
    with JobProgress("train act", 4, every=0.0, stream=log) as bar:
        for step in range(1, 5):
            bar.update(step, f"loss {1 / step:.2f}")
    lines = log.getvalue().splitlines()
    assert lines[0].startswith("train act: 0/4 (0%) started")
    assert lines[-1].startswith("train act: 4/4 (100%) loss 0.25")
    assert len(lines) == 5
