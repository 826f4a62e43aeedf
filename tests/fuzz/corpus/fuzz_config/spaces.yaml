limits:
  max_regions: 8
embedding_spaces:
  - name: clip
    dimension: 512
