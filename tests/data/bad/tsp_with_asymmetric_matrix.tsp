NAME : tsp_with_asymmetric_matrix
TYPE : TSP
COMMENT : malformed on purpose: TYPE TSP but the matrix is asymmetric
DIMENSION : 3
EDGE_WEIGHT_TYPE : EXPLICIT
EDGE_WEIGHT_FORMAT : FULL_MATRIX
EDGE_WEIGHT_SECTION
0 1 2
3 0 4
5 6 0
EOF
