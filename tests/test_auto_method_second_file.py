"""The second model file of the ``--method auto`` test (``tests/test_auto_method.py``), in its own module so that
the two minute-long two-timer runs go to different pytest-xdist workers (``--dist loadfile``)."""

from test_auto_method import check_auto_certifies_a_new_model_file_that_small_gain_cannot


def test_auto_certifies_the_second_new_model_file(tmp_path):
    check_auto_certifies_a_new_model_file_that_small_gain_cannot("performance_saturation", tmp_path)
