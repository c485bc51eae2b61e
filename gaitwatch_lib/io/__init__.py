"""Stage 1, raw recordings: reading and writing the files the lab produces (manual ch. 1 and 5.1).

- :mod:`~gaitwatch_lib.io.recording`: GaitWatch ``.mat`` files and SD-card dumps (channel 23 de-multiplexed)
- :mod:`~gaitwatch_lib.io.qualisys`: Qualisys marker files (QTM MAT v5/v7.3, TSV, C3D), read by content;
  :mod:`~gaitwatch_lib.io.markers` (``MarkerData``), :mod:`~gaitwatch_lib.io.qtm_mat`,
  :mod:`~gaitwatch_lib.io.qtm_tsv`, :mod:`~gaitwatch_lib.io.c3d`: one module per format
- :mod:`~gaitwatch_lib.io.inspect_file`: describe any of them (``gaitwatch inspect``)
- :mod:`~gaitwatch_lib.io.files`: every reader opens its input through it (regular files of bounded size only)
- :mod:`~gaitwatch_lib.io.toml_out`: the one TOML string escaper of the library's TOML writers
"""
