"""One module per LLaRA dataset; each turns warehouse tables into `conversations` rows and
declares its `SPEC` (`spec.DatasetSpec`: generator, checker, pools, variants, role).

Datasets: inbc, dinbc, dinbc_l (main, behaviour cloning, sharing `bc`), rt2, rt2_image
(RT-2-style baselines), loc, det, act, fut, spa, temp (auxiliary), coco_rotation and
coco_put_on_top (actions on imported images, sharing `image_actions`). Around them:
`inputs` (the tables, shard by shard), `samples` (the row, ids, seeded choices, variants),
`answers` (checking boxes in answers), `registry` (the specs, collected from the modules),
`mixtures` (the A..D* configurations), `subsets` (VIMA-0.8k/8k/80k-style episode subsets)
and `check` (every answer against the tables).
"""
