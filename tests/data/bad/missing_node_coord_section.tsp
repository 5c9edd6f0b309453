NAME : missing_node_coord_section
TYPE : TSP
DIMENSION : 4
EDGE_WEIGHT_TYPE : EUC_2D
EOF
