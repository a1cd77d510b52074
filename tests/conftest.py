"""Test-suite configuration: the markers the tests use."""


def pytest_configure(config):
    config.addinivalue_line(
        "markers", "pitfall: a third-party solver behaviour mskqp works around, judged against "
        "the versions it was measured with (tests/pitfalls.py; `pytest -m pitfall`)")
