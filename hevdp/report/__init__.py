"""The reproduction report (``hevdp reproduce``): every chapter-6 study beside the thesis's
values (``thesis_values.yaml``, read through ``values``)."""
