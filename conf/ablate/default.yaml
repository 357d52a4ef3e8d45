# The ablation (paper Sec. 4.2): every variant of conf/experiment/ over these seeds.
variants: [baseline1, baseline2, baseline3, baseline4, baseline5, baseline6, baseline7, kmeans_contacts, full]
seeds: [0, 1, 2]
gallery_objects: 4     # test objects in the gallery (one per category first)
