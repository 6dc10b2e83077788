"""Readers and writers of files: drive cycles, GPS/CAN logs, component maps, configuration.

Everything that touches the file system lives here; :mod:`formulations` builds models from the
arrays these readers return.
"""
