"""Image sizes of the dextac_syringe env tests (a module of its own: ``from conftest import ...`` finds whichever
test folder's conftest comes first on sys.path when several folders are collected in one run)."""

HW = (24, 32)  # (height, width) of every camera in these tests: rendering cost stays small
