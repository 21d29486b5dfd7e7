"""Suite-wide collection order: the tests marked ``long`` first, so that the parallel workers of
``scripts/test`` end together instead of one of them finishing a long test alone."""


def pytest_collection_modifyitems(items):
    items.sort(key=lambda item: item.get_closest_marker("long") is None)  # stable: otherwise as collected
