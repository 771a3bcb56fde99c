import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import tvad_mini as tv  # noqa: E402
from tvad_mini import widgets  # noqa: E402


def test_show_aliasing_finds_every_alias():
    env = tv.make_env("moving_block")
    fig, others = widgets.show_aliasing(env, 6, 3)
    plt.close(fig)
    assert others.tolist() == [[6, 2], [6, 4], [6, 5], [6, 6]]
    fig, others = widgets.show_aliasing(env, 6, 0)
    plt.close(fig)
    assert len(others) == 0


def test_explorer_redraws_on_slider_change(capsys):
    env = tv.make_env("moving_block")
    box = widgets.aliasing_explorer(env)
    x_slider, y_slider = box.children[0].children
    assert (x_slider.max, y_slider.max) == (17, 8)
    x_slider.value, y_slider.value = 0, 4   # the callbacks run without error
    assert "35 other state(s) look the same" in capsys.readouterr().out  # outside a kernel Output prints
    plt.close("all")


def test_aliased_with_excludes_itself():
    env = tv.make_env("moving_block")
    states = widgets.aliased_with(env, np.array([0, 0]))
    assert len(states) == 35 and not (states == [0, 0]).all(axis=1).any()
