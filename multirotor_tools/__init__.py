"""Tools around the library, never imported by it: the workbook's grading (:mod:`.grading`), the
clone's Jupyter save hook and output filter (:mod:`.jupyter_hooks`), numba's cache (:mod:`.numba_cache`).
"""
