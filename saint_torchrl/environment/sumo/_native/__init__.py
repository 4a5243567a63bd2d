"""The native backend's compiled module, ``_sumocpp`` (built from ``interval.cpp`` by ``CMakeLists.txt``).

Import it through :func:`saint_torchrl.environment.sumo.native.native_extension`, which
loads the runtime environment's ``libsumocpp`` first; importing this package loads nothing.
"""
