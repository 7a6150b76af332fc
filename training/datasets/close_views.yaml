# `navid dataset generate --config` for close-up views (depth training data; README, Close-up views):
# 24 views per episode near the world's solids, after 3 obstacles are injected on a drawn route.
close_views:
  views: 24
  injected: 3
