from tests.browser import chromium_driver  # noqa: F401  (the shared browser fixture)
