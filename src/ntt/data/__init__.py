"""Sample storage: splits, shards, the cache, the torch Dataset and the DataModule. Above
:mod:`ntt.sample` and :mod:`ntt.scenario`."""
