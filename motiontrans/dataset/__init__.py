"""Policy datasets: per-session preparation, the shard format and the training loader.

- :mod:`motiontrans.dataset.schema` declares every file, column, dtype and shape (format version 1);
  ``docs/dataset-format.md`` describes the same in prose.
- :mod:`motiontrans.dataset.timeline` slows human episodes down and resamples every episode onto
  the policy's uniform time grid.
- :mod:`motiontrans.dataset.images` centre-crops and resizes camera frames.
- :mod:`motiontrans.dataset.prepare` turns one interim session into one prepared episode.
- :mod:`motiontrans.dataset.shards` concatenates prepared episodes into shards + statistics.
- :mod:`motiontrans.dataset.loader` is the torch ``Dataset`` over the shards.
"""
