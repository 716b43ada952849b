"""Launch buttons (Binder, Colab) only once the repository's url is set in _config.yml.

sphinx-book-theme builds a launch link from the repository's url and, given launch
buttons but no url, stops the build with a TypeError. A copy of the book whose url is
still empty builds without them; setting the url turns them on.
"""


def _without_url_no_launch_buttons(app, config):
    options = config.html_theme_options
    if not options.get("repository_url"):
        options.pop("launch_buttons", None)


def setup(app):
    app.connect("config-inited", _without_url_no_launch_buttons)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
