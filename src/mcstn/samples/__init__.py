"""Training samples: (template, search) pairs cut from a tracklet's scans around a jittered
box, their regression targets' offsets, and point augmentation. Used by the trainer and by
the tracker's first-frame adaptation."""
