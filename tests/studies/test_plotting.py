"""The studies' shared look and their "quantity [unit]" axis labels."""

import imageio.v3 as iio
import matplotlib
import pytest
import xarray as xr

from viscobond.studies import plotting


def test_figure_and_save_apply_the_shared_look(tmp_path):
    fig, ax = plotting.figure(figsize=(4, 3))
    assert fig.get_layout_engine().__class__.__name__ == "ConstrainedLayoutEngine"
    assert ax.xaxis.get_major_ticks()[0].gridline.get_visible()
    assert ax.xaxis.get_major_ticks()[0].label1.get_fontsize() == plotting.STYLE[
        "xtick.labelsize"]
    ax.plot([0, 1], [0, 1])
    path = plotting.save(fig, tmp_path, "look.png")
    assert iio.imread(path).shape[:2] == (3 * plotting.STYLE["savefig.dpi"],
                                          4 * plotting.STYLE["savefig.dpi"])
    # the look is a context: matplotlib's own settings are left as they were
    assert not matplotlib.rcParams["figure.constrained_layout.use"]
    assert not matplotlib.rcParams["axes.grid"]


def test_style_decorator_covers_what_matplotlib_reads_late():
    @plotting.style()
    def draw():
        fig, ax = plotting.figure()
        ax.plot([0, 1], [0, 1], label="line")
        return fig, ax.legend(), ax.set_title("title")

    fig, legend, title = draw()
    assert legend.get_texts()[0].get_fontsize() == plotting.STYLE["legend.fontsize"]
    assert title.get_fontsize() == plotting.STYLE["axes.titlesize"]
    assert fig.axes[0].lines[0].get_linewidth() == plotting.STYLE["lines.linewidth"]
    matplotlib.pyplot.close(fig)


def test_labels_from_the_attrs():
    force = xr.DataArray([1.0], dims="time", name="top_force",
                         attrs={"long_name": "force on the top wall", "units": "N"})
    assert plotting.label(force) == "force on the top wall [N]"
    assert plotting.label(force, units="mN") == "force on the top wall [mN]"
    unnamed = xr.DataArray([1.0], dims="time", name="top_force", attrs={"units": "N"})
    assert plotting.label(unnamed) == "top_force [N]"
    assert plotting.label("strain", "1") == "strain [1]"
    with pytest.raises(ValueError, match="no units for 'strain'"):
        plotting.label("strain")
    with pytest.raises(ValueError, match="no units"):
        plotting.label(xr.DataArray([1.0], dims="time", name="top_force"))
    fig, ax = plotting.figure()
    plotting.label_axes(ax, x=force, y=("strain", "1"))
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("force on the top wall [N]", "strain [1]")
    matplotlib.pyplot.close(fig)
