"""Recording: samples of table columns into an xarray Dataset, streamed to NetCDF."""

from __future__ import annotations

import os

import netCDF4
import numpy as np
import xarray as xr

#: Dimension names of a column's per-row shape.
_ROW_DIMS = {(): (), (3,): ("xyz",), (3, 3): ("xyz", "xyz_")}
#: What a row of each table is: its dimension in files, its name in messages
#: (underscores as spaces).
ROWS = {"particles": "particle", "bonds": "bond", "walls": "wall", "contacts": "contact",
        "wall_contacts": "wall_contact", "meshes": "mesh", "triangles": "triangle",
        "mesh_contacts": "mesh_contact", "cell": "cell"}
#: Entity dimension of each table a Recorder samples (those of fixed rows).
ENTITY_DIM = {t: ROWS[t] for t in ("particles", "bonds", "walls", "meshes", "triangles",
                                   "cell")}


def variable_dims(table: str, column) -> tuple[str, ...]:
    """Dims of one recorded column, without the leading time."""
    return (ENTITY_DIM.get(table, table), *_ROW_DIMS[column.shape])


def variable_attrs(column) -> dict:
    return {"units": column.unit, "long_name": column.doc}


class NetCDFStream:
    """Appends samples along an unlimited ``time`` dimension of a NetCDF4 file,
    flushing after each, so a killed run leaves every finished sample readable.

    ``variables`` maps name -> (dims, dtype, attrs, timed); untimed variables
    (like ``broken_time``) hold their latest value.
    """

    def __init__(self, path, variables: dict, sizes: dict, attrs: dict):
        self.path = os.fspath(path)
        self.variables = variables
        self.sizes = sizes
        self.attrs = attrs
        self.nc = None
        self.count = 0

    def open(self):
        if self.nc is not None:
            return
        if self.count:  # a later run of the same scene appends
            self.nc = netCDF4.Dataset(self.path, "a")
            self.nc.setncatts(_nc_attrs(self.attrs))
            return
        os.makedirs(os.path.dirname(os.path.abspath(self.path)), exist_ok=True)
        nc = netCDF4.Dataset(self.path, "w", format="NETCDF4")
        nc.createDimension("time", None)
        for dim, size in self.sizes.items():
            nc.createDimension(dim, size)
        v = nc.createVariable("time", "f8", ("time",), fill_value=False)
        v.setncatts({"units": "s", "long_name": "time"})
        v = nc.createVariable("step", "i8", ("time",), fill_value=False)
        v.setncatts({"units": "1", "long_name": "step index"})
        for name, (dims, dtype, attrs, timed) in self.variables.items():
            dims = ("time", *dims) if timed else dims
            is_bool = np.dtype(dtype) == np.bool_
            v = nc.createVariable(name, "i1" if is_bool else np.dtype(dtype), dims,
                                  fill_value=False)
            v.setncatts({**attrs, **({"dtype": "bool"} if is_bool else {}),
                         **({"coordinates": "step"} if timed else {})})
        nc.setncatts(_nc_attrs(self.attrs))
        self.nc = nc

    def append(self, time: float, step: int, values: dict):
        nc = self.nc
        k = self.count
        nc["time"][k] = time
        nc["step"][k] = step
        for name, a in values.items():
            if a.dtype == np.bool_:
                a = a.astype(np.int8)
            if self.variables[name][3]:
                nc[name][k] = a
            else:
                nc[name][:] = a
        nc.sync()
        self.count += 1

    def close(self):
        if self.nc is not None:
            self.nc.close()
            self.nc = None


def _nc_attrs(attrs):
    return {k: ("none" if v is None else v) for k, v in attrs.items()}


def build_dataset(variables: dict, sizes: dict, times, steps, samples: dict,
                  attrs: dict) -> xr.Dataset:
    """The in-memory twin of what :class:`NetCDFStream` writes."""
    data = {}
    for name, (dims, dtype, vattrs, timed) in variables.items():
        shape = tuple(sizes[d] for d in dims)
        if timed:
            dims, shape = ("time", *dims), (len(times), *shape)
        data[name] = (dims, np.asarray(samples[name], dtype=dtype).reshape(shape), vattrs)
    coords = {
        "time": ("time", np.asarray(times, dtype=np.float64), {"units": "s", "long_name": "time"}),
        "step": ("time", np.asarray(steps, dtype=np.int64),
                 {"units": "1", "long_name": "step index"}),
    }
    return xr.Dataset(data, coords=coords, attrs=_nc_attrs(attrs))
