# Tests of sim/ (tests/sim/<module>_test.cc), with predrecon_add_test from tests/CMakeLists.txt.
