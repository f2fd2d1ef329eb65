# The documentation site: the user guide in docs/ and the API reference
# generated from the docstrings (numpydoc style) by mkdocstrings.
# Build it with `mkdocs build --strict --site-dir /tmp/cogskills-site`; a
# broken link, an unknown cross-reference, a docstring that does not parse or
# a page missing from the nav fails the build.  The site works offline, opened
# from its files: search (the theme's offline plugin, with the Web Worker
# shim it needs shipped in docs/assets), maths (MathJax from the docs extra's
# django-static-mathjax, added to the site by docs/hooks/mathjax.py) and no
# web fonts.
site_name: cogskills
# where the site is served; the default is the local address docs/site.md
# serves it on (set COGSKILLS_SITE_URL to the published address)
site_url: !ENV [COGSKILLS_SITE_URL, "http://127.0.0.1:8000/"]
site_description: >-
  Learned manipulation skills for underwater intervention robots: Bayesian
  interpretation, a B-tree skill memory over SQL, GMM/GMR, attractor DMP and
  parametric DMP, and a PyBullet I-AUV.
docs_dir: docs
strict: true

theme:
  name: material
  font: false            # no web fonts: the site reads offline
  features:
    - navigation.sections
    - navigation.top
    - navigation.footer
    - content.code.copy
    - search.highlight
  palette:
    - media: "(prefers-color-scheme: light)"
      scheme: default
      primary: indigo
      toggle: {icon: material/brightness-7, name: Dark mode}
    - media: "(prefers-color-scheme: dark)"
      scheme: slate
      primary: indigo
      toggle: {icon: material/brightness-4, name: Light mode}

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.details
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.superfences

plugins:
  - search
  - offline
  - autorefs:
      resolve_closest: true
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            docstring_section_style: table
            docstring_options:
              ignore_init_summary: true
            extensions:
              - docs/api/sphinx_roles.py
            merge_init_into_class: true
            members_order: source
            filters: ["!^_"]
            show_root_heading: true
            show_if_no_docstring: true
            show_root_full_path: true
            show_source: false
            show_bases: true
            show_signature_annotations: true
            separate_signature: true
            signature_crossrefs: true
            show_symbol_type_heading: true
            show_symbol_type_toc: true
            relative_crossrefs: true
            scoped_crossrefs: true
            heading_level: 1

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

exclude_docs: |
  /api/sphinx_roles.py
  /hooks/

hooks:
  - docs/hooks/mathjax.py

extra:
  # the offline plugin's Web Worker shim for file:// pages, shipped instead of
  # loaded from a CDN (a polyfill whose address names iframe-worker stands in)
  polyfills:
    - assets/javascripts/iframe-worker-shim.js

extra_javascript:
  - assets/javascripts/mathjax-config.js
  - assets/mathjax/tex-svg-full.js

nav:
  - Home: index.md
  - User guide:
      - "Architecture: packages, tasks, ports": architecture.md
      - Data model: data-model.md
      - GMM encoding and GMR: skills-gmm.md
      - Attractor DMP and p-DMP: dmp.md
      - Skill memory: memory.md
      - Interpretation: interpretation.md
      - Simulated I-AUV and valve world: scenarios.md
      - "Physics engines: PyBullet and MuJoCo": engines.md
      - Pick world: pick.md
      - "Open scenes: tracks": tracks.md
      - "Open scenes: decision and approach": scenes.md
      - "Open scenes: the robot's run": scene-runs.md
      - Autonomy: autonomy.md
      - Teleoperation: teleop.md
      - "Reliability: the files written": reliability.md
      - Gymnasium environments: gymnasium.md
      - Input limits: limits.md
      - The papers, side by side: papers.md
      - References: references.md
      - This site: site.md
  - API reference:
      - api/index.md
      - cogskills: api/cogskills.md
      - cogskills.labels: api/labels.md
      - cogskills.skills: api/skills.md
      - cogskills.interpretation: api/interpretation.md
      - cogskills.memory: api/memory.md
      - cogskills.execution: api/execution.md
      - cogskills.tasks: api/tasks.md
      - cogskills.reports: api/reports.md
      - cogskills.io: api/io.md
      - cogskills.validation: api/validation.md
      - cogskills.datasets: api/datasets.md
      - cogskills.geometry: api/geometry.md
      - cogskills.progress: api/progress.md
      - cogskills.testing: api/testing.md
      - memory_db: api/memory_db.md
      - trainers: api/trainers.md
      - scenarios: api/scenarios.md
      - scenarios.valve: api/valve.md
      - scenarios.pick: api/pick.md
      - scenarios.pick_scene: api/pick_scene.md
      - scenarios.expert: api/expert.md
      - scenarios.expert_pick: api/expert_pick.md
      - scenarios.expert_scene: api/expert_scene.md
      - scenarios.iauv: api/iauv.md
      - scenarios.arm: api/arm.md
      - scenarios.vehicle: api/vehicle.md
      - scenarios.vehicle_model: api/vehicle_model.md
      - scenarios.current: api/current.md
      - scenarios.sensors: api/sensors.md
      - scenarios.navigation: api/navigation.md
      - scenarios.estimator: api/estimator.md
      - missions: api/missions.md
      - missions.campaigns: api/campaigns.md
      - missions.teleop: api/teleop.md
