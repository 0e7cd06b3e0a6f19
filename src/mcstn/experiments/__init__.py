"""The paper's experiments: ablation studies (:mod:`.ablation`), paper-layout tables
(:mod:`.report`) and the paper's own numbers (:mod:`.paper`)."""
